import time, numpy as np, torch, occrwkv
torch.set_num_threads(1)
rng = np.random.default_rng(0)
for cfgname in ('tiny', 'nav'):
    m = occrwkv.build('occrwkv', cfgname)
    cfg = m.cfg
    X, Y, Z = cfg.sizes
    lo = np.array([l for l, _ in cfg.lims]); hi = np.array([h for _, h in cfg.lims])
    P = 20000 if cfgname == 'nav' else 2000
    pts = np.concatenate([rng.uniform(lo, hi, (P, 3)), rng.uniform(0, 1, (P, 1))], 1).astype(np.float32)
    idx = np.floor((pts[:, :3] - lo) / cfg.voxel_m).astype(int)
    occ = np.zeros((X, Y, Z), bool); occ[idx[:, 0], idx[:, 1], idx[:, 2]] = True
    l, p = m.predict(pts, occ)
    print(cfgname, l.shape, p.shape, p.sum(0).mean())
    t = time.perf_counter(); n = 3
    for _ in range(n): m.predict(pts, occ)
    print(' s/frame', (time.perf_counter() - t) / n)
    m.train()
    b = {'points': torch.from_numpy(np.concatenate([np.zeros((P, 1), np.float32), pts], 1)),
         'point_labels': torch.from_numpy(rng.integers(0, 20, P)),
         'occupancy': torch.from_numpy(occ[None].astype(np.float32)),
         'label': torch.from_numpy(rng.integers(0, 20, (1, X, Y, Z)))}
    for s in (2, 4, 8):
        b[f'label_1_{s}'] = torch.from_numpy(rng.integers(0, 20, (1, X // s, Y // s, Z // s)))
    t = time.perf_counter()
    o = m(b); tot, parts = m.loss(o, b); tot.backward()
    print(' train step', time.perf_counter() - t, parts)
