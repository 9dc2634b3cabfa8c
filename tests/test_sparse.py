"""Submanifold sparse conv == dense masked Conv3d (values and gradients); scatter ops vs loops."""

import pytest
import torch
import torch.nn.functional as F

from occrwkv.ops.scatter import scatter_count, scatter_max, scatter_mean, scatter_sum, unique_voxels
from occrwkv.ops.sparse import SparseTensor, SubMConv3d, build_rulebook


def random_sparse(seed, B=2, shape=(6, 5, 4), C=3, density=0.3, dtype=torch.float64):
    g = torch.Generator().manual_seed(seed)
    mask = torch.rand(B, *shape, generator=g) < density
    coords = mask.nonzero()
    coords = coords[torch.randperm(len(coords), generator=g)]          # order must not matter
    feats = torch.randn(len(coords), C, generator=g, dtype=dtype)
    return SparseTensor(feats, coords, shape, B)


def dense_masked(feats, coords, shape, B, weight, bias):
    X, Y, Z = shape
    grid = feats.new_zeros(B, X, Y, Z, feats.shape[1])
    b, x, y, z = coords.unbind(1)
    grid = grid.index_put((b, x, y, z), feats).permute(0, 4, 1, 2, 3)
    out = F.conv3d(grid, weight, bias, padding=weight.shape[-1] // 2)
    return out.permute(0, 2, 3, 4, 1)[b, x, y, z]


@pytest.mark.parametrize("mode", ["im2col", "offsets"])
@pytest.mark.parametrize("k,bias", [(3, False), (3, True), (1, False), (5, False)])
def test_values_and_gradients_equal_dense(mode, k, bias):
    st = random_sparse(seed=k + 10 * bias)
    torch.manual_seed(0)
    conv = SubMConv3d(3, 4, k, bias=bias, mode=mode).double()
    feats = st.features.clone().requires_grad_()
    out = conv(st.replace_feature(feats)).features
    gout = torch.randn_like(out)
    (out * gout).sum().backward()
    g_feat, g_w = feats.grad.clone(), conv.weight.grad.clone()

    feats2 = st.features.clone().requires_grad_()
    w2 = conv.weight.detach().clone().requires_grad_()
    b2 = conv.bias.detach().clone() if bias else None
    ref = dense_masked(feats2, st.coords, st.spatial_shape, st.batch_size, w2, b2)
    (ref * gout).sum().backward()
    assert out.shape == (st.num_active, 4)
    assert torch.allclose(out, ref, atol=1e-12)
    assert torch.allclose(g_feat, feats2.grad, atol=1e-12)
    assert torch.allclose(g_w, w2.grad, atol=1e-12)


def test_rulebook_is_cached_and_shared():
    st = random_sparse(seed=1)
    c1, c2 = SubMConv3d(3, 3, 3, indice_key="s1"), SubMConv3d(3, 3, 3, indice_key="s1")
    a = c1(st.replace_feature(st.features.float()))
    rb = st.indice_dict[("s1", 3)]
    b = c2(a)
    assert b.indice_dict is st.indice_dict and st.indice_dict[("s1", 3)] is rb and len(st.indice_dict) == 1
    # neighbour table: the centre column is the identity, others point to the right voxel or N
    N = st.num_active
    assert torch.equal(rb.neighbours[:, 13], torch.arange(N))
    j = 22                                        # kernel order (dx, dy, dz) row-major: (+1, 0, 0)
    dx, dy, dz = j // 9 - 1, (j // 3) % 3 - 1, j % 3 - 1
    lookup = {tuple(c.tolist()): i for i, c in enumerate(st.coords)}
    for i, c in enumerate(st.coords.tolist()):
        want = lookup.get((c[0], c[1] + dx, c[2] + dy, c[3] + dz), N)
        assert rb.neighbours[i, j].item() == want


@pytest.mark.parametrize("k", [3, 5])
def test_dense_table_and_sorted_search_give_the_same_rulebook(k, monkeypatch):
    import occrwkv.ops.sparse as sparse
    st = random_sparse(seed=3 + k, B=3, shape=(7, 6, 5))
    dense = build_rulebook(st.coords, st.spatial_shape, k)
    monkeypatch.setattr(sparse, "DENSE_TABLE_ENTRIES", 0)
    searched = build_rulebook(st.coords, st.spatial_shape, k)
    assert torch.equal(dense.neighbours, searched.neighbours)
    N = st.num_active
    for j, (src, dst) in enumerate(dense.pairs):  # pairs = the found entries of column j
        assert torch.equal(src, dense.neighbours[dst, j]) and bool((src < N).all())
        assert len(dst) == int((dense.neighbours[:, j] < N).sum())


def test_dense_and_batchnorm_on_active_sites():
    st = random_sparse(seed=2, dtype=torch.float32)
    d = st.dense()
    assert d.shape == (2, 3, 6, 5, 4)
    b, x, y, z = st.coords.unbind(1)
    assert torch.equal(d.permute(0, 2, 3, 4, 1)[b, x, y, z], st.features)
    assert d.abs().sum() == pytest.approx(st.features.abs().sum().item(), rel=1e-5)
    bn = torch.nn.BatchNorm1d(3).train()
    out = bn(st.features)
    assert torch.allclose(out.mean(0), torch.zeros(3), atol=1e-5)   # statistics over active sites


def test_empty_and_edge_inputs():
    st = SparseTensor(torch.zeros(0, 2), torch.zeros(0, 4, dtype=torch.long), (4, 4, 4), 1)
    assert SubMConv3d(2, 3).forward(st).features.shape == (0, 3)
    one = SparseTensor(torch.ones(1, 1), torch.tensor([[0, 3, 3, 3]]), (4, 4, 4), 1)
    conv = SubMConv3d(1, 1, 3)
    assert torch.allclose(conv(one).features, conv.weight[0, 0, 1, 1, 1].view(1, 1))
    with pytest.raises(ValueError):
        build_rulebook(one.coords, (4, 4, 4), 2)


def test_scatter_ops_match_loops():
    g = torch.Generator().manual_seed(0)
    src = torch.randn(30, 3, generator=g, dtype=torch.float64)
    idx = torch.randint(0, 6, (30,), generator=g)
    idx[idx == 4] = 5                           # segment 4 empty
    M = 7
    s, m, mx, cnt = scatter_sum(src, idx, M), scatter_mean(src, idx, M), scatter_max(src, idx, M), scatter_count(idx, M)
    for j in range(M):
        sel = src[idx == j]
        if len(sel) == 0:
            assert s[j].abs().sum() == 0 and m[j].abs().sum() == 0 and mx[j].abs().sum() == 0 and cnt[j] == 0
            continue
        assert torch.allclose(s[j], sel.sum(0)) and torch.allclose(m[j], sel.mean(0))
        assert torch.equal(mx[j], sel.max(0).values) and cnt[j] == len(sel)
    # max of negatives stays negative (include_self=False: the zero init is not a candidate)
    assert scatter_max(-src.abs() - 1, idx, M)[0].max() < -1
    srcg = src.clone().requires_grad_()
    scatter_max(srcg, idx, M).sum().backward()
    assert srcg.grad.sum().item() == pytest.approx(3 * len(idx.unique()))


def test_unique_voxels_matches_torch_unique():
    g = torch.Generator().manual_seed(1)
    coords = torch.stack([torch.randint(0, 2, (500,), generator=g), torch.randint(0, 40, (500,), generator=g),
                          torch.randint(0, 40, (500,), generator=g), torch.randint(0, 8, (500,), generator=g)], 1)
    coords = torch.cat([coords, coords[:100]])                # duplicates
    u, inv = unique_voxels(coords)
    u2, inv2 = torch.unique(coords, dim=0, return_inverse=True)
    assert torch.equal(u, u2) and torch.equal(inv, inv2) and torch.equal(u[inv], coords)
    with pytest.raises(ValueError):
        unique_voxels(torch.tensor([[0, -1, 0, 0]]))


def test_no_grad_chunked_im2col_equals_the_whole_matrix(monkeypatch):
    import occrwkv.ops.sparse as sparse

    st = random_sparse(seed=7, shape=(8, 7, 6), C=3, density=0.4, dtype=torch.float32)
    torch.manual_seed(0)
    conv = SubMConv3d(3, 4, 3, mode="im2col")
    whole = conv(st.replace_feature(st.features.clone().requires_grad_())).features.detach()
    monkeypatch.setattr(sparse, "CHUNK_BYTES", 1)   # the 64-row minimum: several chunks
    with torch.no_grad():
        chunked = conv(st).features
    assert st.num_active > 64 and torch.equal(chunked, whole)


# ---- the spconv backend (CUDA's default when spconv is installed) ------------------------

def test_the_spconv_backend_computes_the_same_convolution():
    """On the CPU spconv runs forward only, which is enough to pin down its weight layout,
    kernel orientation and site order against this module's kernels."""
    pytest.importorskip("spconv.pytorch")
    from occrwkv.ops.sparse import sparse_backend

    st = random_sparse(3, B=2, shape=(9, 8, 6), C=5, density=0.35, dtype=torch.float32)
    conv = SubMConv3d(5, 7, 3, bias=True, indice_key="k")
    keys = set(conv.state_dict())
    with torch.no_grad():
        with sparse_backend("torch"):
            ours = conv(st).features
        with sparse_backend("spconv"):
            theirs = conv(st).features
            again = conv(st.replace_feature(2 * st.features)).features   # spconv's cached rulebook
    assert ("spconv",) in st.indice_dict and ("k", 3) in st.indice_dict
    torch.testing.assert_close(theirs, ours, atol=1e-5, rtol=1e-5)
    torch.testing.assert_close(again, 2 * ours - conv.bias, atol=2e-5, rtol=1e-5)
    assert set(conv.state_dict()) == keys          # checkpoints do not depend on the backend


def test_auto_never_hands_cpu_tensors_to_spconv(monkeypatch):
    import occrwkv.ops.sparse as sparse

    def boom():
        raise AssertionError("spconv was consulted for a CPU tensor")

    monkeypatch.setattr(sparse, "_spconv", boom)
    monkeypatch.delenv(sparse.BACKEND_ENV, raising=False)
    st = random_sparse(4, dtype=torch.float32)
    conv = SubMConv3d(3, 4, 3)
    torch.testing.assert_close(conv(st).features, dense_masked(st.features, st.coords, st.spatial_shape, 2,
                                                               conv.weight, None), atol=1e-5, rtol=1e-5)


def test_asking_for_spconv_without_it_or_a_bad_backend_is_one_clear_error(monkeypatch):
    import occrwkv.ops.sparse as sparse

    monkeypatch.setattr(sparse, "_spconv", lambda: None)
    conv, st = SubMConv3d(3, 4, 3), random_sparse(5, dtype=torch.float32)
    with sparse.sparse_backend("spconv"), pytest.raises(RuntimeError, match="spconv is not installed"):
        conv(st)
    with pytest.raises(ValueError, match="must be one of auto, torch, spconv"):
        with sparse.sparse_backend("cudnn"):
            pass
    monkeypatch.setenv(sparse.BACKEND_ENV, "fast")
    with pytest.raises(ValueError, match="OCCRWKV_SPARSE_BACKEND='fast'"):
        conv(st)
    monkeypatch.setenv(sparse.BACKEND_ENV, "torch")
    assert conv(st).features.shape == (st.num_active, 4)
