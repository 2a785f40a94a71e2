import pickle, json, numpy as np, sys
from planners.sfc.polytope import excluded_distance
d = pickle.load(open(sys.argv[1], "rb")); caps, tr = d["caps"], d["traj"]
obs = json.loads(str(tr["obstacles_json"]))
R = 0.25
def cyl_dist(p, o):  # distance from point to cylinder surface (vertical, full height)
    c = np.array(o["center"]); h = o["height"]
    dxy = np.linalg.norm(p[:2] - c[:2]) - o["radius"]
    dz = max(abs(p[2] - c[2]) - h / 2, 0)
    return np.hypot(max(dxy, 0), dz) if dxy > 0 or dz > 0 else dxy
def cyl_surface(o, n=72, zs=np.linspace(0, 3, 61)):
    c = np.array(o["center"]); a = np.linspace(0, 2*np.pi, n, endpoint=False)
    return np.array([[c[0]+o["radius"]*np.cos(t), c[1]+o["radius"]*np.sin(t), z] for t in a for z in zs])
print("types", {o["type"] for o in obs})
for k in range(int(sys.argv[2]), len(caps)):
    c = caps[k]; p = c["state"][:3]; v = c["state"][7:10] if len(c["state"])>9 else None
    ds = [cyl_dist(p, o) for o in obs]; j = int(np.argmin(ds))
    line = f"{k:2d} p={np.round(p,3)} near#{j} d={ds[j]-0.2:.3f} fb={c['fallback']} chk={c['checked']} st={c['status'][:38]} poly={c['pstatus']} dmin={c['pinfo'].get('d_min') if c['pinfo'] else None} cmd={np.round(c['command'],2)}"
    if c["A"] is not None and c["A"].shape[0]:
        A, b = c["A"], c["b"]
        hits = c["hits"]
        ex = excluded_distance(A, b, hits) if hits.shape[0] else np.array([np.inf])
        # true obstacle surface inside inflated polytope?
        worst = np.inf
        for o in obs:
            s = cyl_surface(o); e = excluded_distance(A, b, s); worst = min(worst, e.min())
        line += f" nf={A.shape[0]} hitsex_min={ex.min():.3f} (R={R}) trueex_min={worst:.3f} nhits={hits.shape[0]} slack0={np.min(b-A@p):.3f}"
    if c["plan"] is not None:
        pl = c["plan"]; dd = min(min(cyl_dist(q, o) for o in obs) for q in pl) - 0.2
        line += f" plan_minclr={dd:.3f}"
    print(line)
