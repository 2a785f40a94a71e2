import pickle, json, numpy as np, sys
d = pickle.load(open(sys.argv[1], "rb")); caps, tr = d["caps"], d["traj"]
P, V = tr["pos"], tr["vel"]
tau, k = 0.4233, 1.0075
for s in range(28, 47):
    c = caps[s]
    if c["A"] is None or not c["A"].shape[0]: print(s, c["pstatus"]); continue
    A, b = c["A"], c["b"]; p, v = P[s], V[s]
    sl = b - A @ p; vn = A @ v
    # stopping overshoot along each normal under u=0: v_n * tau; need slack - 0.05 (constraint margin) >= v_n*tau
    need = np.maximum(vn, 0) * tau
    j = np.argmin(sl - 0.05 - need)
    # the hit that defines face j: nearest hit to the plane
    h = c["hits"]; dist_plane = h @ A[j] - b[j]; q = h[np.argmin(np.abs(dist_plane - 0.25))]
    print(f"{s} {c['fallback']:9s} tight face slack {sl[j]:.3f} v.n {vn[j]:+.2f} m/s (stop needs {need[j]:.3f}+0.05) n={np.round(A[j],2)} its hit at {np.linalg.norm(q-p):.2f} m; nearest hit {c['pinfo']['d_min']:.2f} m; repair={c['pinfo'].get('repair')} faces={A.shape[0]} min(slack-0.05-need)={np.min(sl-0.05-need):+.3f}")
