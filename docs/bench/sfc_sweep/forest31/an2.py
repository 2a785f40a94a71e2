import pickle, json, numpy as np, sys
d = pickle.load(open(sys.argv[1], "rb")); caps, tr = d["caps"], d["traj"]
obs = json.loads(str(tr["obstacles_json"]))
print(9, obs[9]); print(4, obs[4])
P = tr["pos"]; V = tr["vel"]
c33 = caps[33]; pl = c33["plan"]
print("plan33 shape", pl.shape)
print("plan33 first pts", np.round(pl[:12], 3)); print("plan33 last", np.round(pl[-5:], 3))
for k in range(33, 50): print(k, np.round(P[k],3), np.round(V[k],2), "cmd", np.round(caps[k]["command"],2), caps[k]["fallback"])
def dd(p, o):
    c=np.array(o["center"]); return np.linalg.norm(p[:2]-c[:2])-o["radius"]-0.2
print("plan33 min clr to #9:", min(dd(q, obs[9]) for q in pl), "to #4", min(dd(q, obs[4]) for q in pl))
h = c33["hits"]; c9 = np.array(obs[9]["center"])
r9 = np.linalg.norm(h[:, :2]-c9[:2], axis=1); on9 = r9 < obs[9]["radius"]+0.02
print("hits on #9 at step 33:", on9.sum(), "z range", h[on9,2].min() if on9.any() else None, h[on9,2].max() if on9.any() else None)
A, b = c33["A"], c33["b"]
# how deep into the inflated polytope does tree 9 surface reach: sample cylinder surface at drone-ish heights
a = np.linspace(0, 2*np.pi, 360); zs = np.linspace(1.0, 1.8, 41)
S = np.array([[c9[0]+obs[9]["radius"]*np.cos(t), c9[1]+obs[9]["radius"]*np.sin(t), z] for t in a for z in zs])
ex = np.max(S @ A.T - b, axis=1); i = ex.argmin(); print("tree9 surface min excluded dist", ex[i], "at", S[i])
# nearest hit to that point
j = np.argmin(np.linalg.norm(h - S[i], axis=1)); print("nearest hit", h[j], np.linalg.norm(h[j]-S[i]))
print("ray dirs near: hits on #9 xy angles", np.round(np.degrees(np.arctan2(h[on9,1]-c33['state'][1], h[on9,0]-c33['state'][0])),1)[:60])
print("hit z on 9", np.round(h[on9,2],2)[:60])
