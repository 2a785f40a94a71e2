import pickle, json, numpy as np, sys
from planners.mpc.model import transition
d = pickle.load(open(sys.argv[1], "rb")); caps, tr = d["caps"], d["traj"]
obs = json.loads(str(tr["obstacles_json"]))
P, V = tr["pos"], tr["vel"]
k, tau = 1.0075, 0.4233
A, B = transition(k, tau, 0.1)
def dd(p, o):
    c=np.array(o["center"]); return np.linalg.norm(p[:2]-c[:2])-o["radius"]-0.2
for start in (33, 41):
    x = np.concatenate([P[start], V[start]])
    print("model from step", start, "with the flown commands")
    for s in range(start, 50):
        u = caps[s]["command"]; x = A @ x + B @ u
        print(f"  {s+1} model {np.round(x[:3],3)} real {np.round(P[s+1],3)} err {np.round(P[s+1]-x[:3],3)} vmodel {np.round(x[3],2)} vreal {np.round(V[s+1,0],2)}")
# #4 hits at step 33 and polytope optimism for #4
c33 = caps[33]; h = c33["hits"]; Ap, bp = c33["A"], c33["b"]
for j in (4, 9):
    o = obs[j]; c = np.array(o["center"])
    on = np.linalg.norm(h[:, :2]-c[:2], axis=1) < o["radius"]+0.02
    a = np.linspace(0, 2*np.pi, 720); zs = np.linspace(1.0, 1.8, 41)
    S = np.array([[c[0]+o["radius"]*np.cos(t), c[1]+o["radius"]*np.sin(t), z] for t in a for z in zs])
    for step in (33, 34, 38, 41):
        cs = caps[step]; ex = np.max(S @ cs["A"].T - cs["b"], axis=1)
        onk = np.linalg.norm(cs["hits"][:, :2]-c[:2], axis=1) < o["radius"]+0.02
        p0 = cs["state"][:3]
        ang = np.degrees(np.arctan2(cs["hits"][onk,1]-p0[1], cs["hits"][onk,0]-p0[0]))
        rel = c[:2]-p0[:2]; dist = np.linalg.norm(rel); half = np.degrees(np.arcsin(o["radius"]/dist)); cen = np.degrees(np.arctan2(rel[1], rel[0]))
        print(f"tree#{j} step {step}: hits {onk.sum()}, hit azimuths [{ang.min() if onk.any() else np.nan:.1f},{ang.max() if onk.any() else np.nan:.1f}] true extent [{cen-half:.1f},{cen+half:.1f}] range {dist:.2f}; min excluded dist of true surface {ex.min():.3f} (need >= 0.25 + 0.05 plan margin for a safe region)")
