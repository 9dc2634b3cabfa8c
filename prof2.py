import time, numpy as np, torch, occrwkv, sys
torch.set_num_threads(int(sys.argv[1]) if len(sys.argv) > 1 else 1)
rng = np.random.default_rng(0)
m = occrwkv.build('occrwkv', 'nav').eval()
cfg = m.cfg; X, Y, Z = cfg.sizes
lo = np.array([l for l, _ in cfg.lims]); hi = np.array([h for _, h in cfg.lims])
P = 20000
pts = np.concatenate([rng.uniform(lo, hi, (P, 3)), rng.uniform(0, 1, (P, 1))], 1).astype(np.float32)
idx = np.floor((pts[:, :3] - lo) / cfg.voxel_m).astype(int)
occ = np.zeros((X, Y, Z), bool); occ[idx[:, 0], idx[:, 1], idx[:, 2]] = True
times = {}
def pre(mod, inp): mod._t = time.perf_counter()
def post(mod, inp, out): times[mod._n] = times.get(mod._n, 0) + time.perf_counter() - mod._t
for n, c in list(m.named_modules()):
    if n and not isinstance(c, torch.nn.ModuleList):
        c._n = n; c.register_forward_pre_hook(pre); c.register_forward_hook(post)
b = m.make_batch(pts, occ)
with torch.no_grad():
    m(b); times.clear()
    t = time.perf_counter(); m(b); print('total', time.perf_counter() - t)
for k, v in sorted(times.items(), key=lambda kv: -kv[1])[:25]: print(f'{k:30s} {v*1000:.1f} ms')
