import pickle, json, numpy as np, sys
d = pickle.load(open(sys.argv[1], "rb")); caps, tr = d["caps"], d["traj"]
obs = json.loads(str(tr["obstacles_json"]))
c = caps[33]; pl = c["plan"]; h = c["hits"]
print("plan33 slack in own polytope (min over samples):", np.min(np.min(c["b"][None] - pl @ c["A"].T, axis=1)).round(4))
for j in (4, 9):
    o = obs[j]; cc = np.array(o["center"])
    on = np.linalg.norm(h[:, :2]-cc[:2], axis=1) < o["radius"]+0.02
    dh = np.min(np.linalg.norm(pl[:, None, :] - h[None, on, :], axis=2), axis=1)
    ds = np.linalg.norm(pl[:, :2]-cc[:2], axis=1) - o["radius"]
    i = np.argmin(ds)
    print(f"tree#{j}: plan33 sample {i}: {dh[i]:.3f} m from the nearest of its {on.sum()} hits, {ds[i]:.3f} m from its true surface (agent radius 0.20); min over plan to hits {dh.min():.3f}")
    # all hits (any obstacle) distance from plan
print("plan33 min distance to any hit:", np.min(np.linalg.norm(pl[:, None, :] - h[None], axis=2)).round(3))
for s in (41, 44, 46):
    cs = caps[s]; print(s, "n hits", cs["hits"].shape[0], "status", cs["pstatus"])
