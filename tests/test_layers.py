"""The fast CPU layers equal the torch layers they replace, in values and gradients."""

import pytest
import torch

from occrwkv.models.base import first_argmax
from occrwkv.models.common import Conv3d, Pointwise2d


@pytest.mark.parametrize("cin,cout,dilation,bias,batch", [
    (1, 8, 1, True, 1),      # input layer: no input gradient needed in practice, but computed
    (3, 4, 2, True, 2),
    (4, 5, 3, False, 1),
])
def test_onednn_conv3d_matches_torch_conv3d_with_gradients(cin, cout, dilation, bias, batch):
    torch.manual_seed(0)
    fast = Conv3d(cin, cout, 3, padding=dilation, dilation=dilation, bias=bias)
    ref = torch.nn.Conv3d(cin, cout, 3, padding=dilation, dilation=dilation, bias=bias)
    ref.load_state_dict(fast.state_dict())
    x = torch.randn(batch, cin, 6, 9, 7, requires_grad=True)
    y = fast(x)
    g = torch.randn_like(y)
    (y * g).sum().backward()
    gx = x.grad.clone()
    x.grad = None
    y_ref = ref(x)
    (y_ref * g).sum().backward()
    assert torch.allclose(y, y_ref, atol=1e-4)
    assert torch.allclose(gx, x.grad, atol=1e-4)
    assert torch.allclose(fast.weight.grad, ref.weight.grad, atol=1e-3)
    if bias:
        assert torch.allclose(fast.bias.grad, ref.bias.grad, atol=1e-3)


def test_strided_conv3d_keeps_autograd_backward():
    torch.manual_seed(1)
    fast = Conv3d(2, 3, 7, stride=2, padding=3)
    ref = torch.nn.Conv3d(2, 3, 7, stride=2, padding=3)
    ref.load_state_dict(fast.state_dict())
    x = torch.randn(1, 2, 8, 10, 12)
    fast(x).sum().backward()
    ref(x).sum().backward()
    assert torch.allclose(fast.weight.grad, ref.weight.grad, atol=1e-3)


@pytest.mark.parametrize("bias", [True, False])
def test_pointwise2d_is_a_1x1_conv2d(bias):
    torch.manual_seed(2)
    fast = Pointwise2d(5, 7, bias=bias).double()
    ref = torch.nn.Conv2d(5, 7, 1, bias=bias).double()
    ref.load_state_dict(fast.state_dict())
    x = torch.randn(3, 5, 4, 6, dtype=torch.float64, requires_grad=True)
    y = fast(x)
    g = torch.randn_like(y)
    (y * g).sum().backward()
    gx = x.grad.clone()
    x.grad = None
    (ref(x) * g).sum().backward()
    assert torch.allclose(y, ref(x)) and torch.allclose(gx, x.grad)
    assert torch.allclose(fast.weight.grad, ref.weight.grad)


def test_first_argmax_equals_torch_argmax_and_takes_the_first_of_ties():
    torch.manual_seed(3)
    x = torch.randn(20, 1000)
    assert torch.equal(first_argmax(x).long(), x.max(dim=0).indices)
    top = x.amax(dim=0) + 1.0
    x[4], x[11] = top, top                      # exact tie between classes 4 and 11
    assert (first_argmax(x) == 4).all() and first_argmax(x).dtype == torch.uint8
    x[0, 7] = float("nan")
    with pytest.raises(ValueError, match="NaN"):
        first_argmax(x)


def test_sconet_fused_eval_head_equals_the_layer_by_layer_head(monkeypatch):
    import occrwkv
    import occrwkv.models.sconet as sconet

    torch.manual_seed(0)
    model = occrwkv.build("sconet", "tiny").eval()
    # non-trivial BatchNorm statistics, so that folding them into the convs is exercised
    for m in model.modules():
        if isinstance(m, torch.nn.modules.batchnorm._BatchNorm):
            m.running_mean.uniform_(-0.5, 0.5)
            m.running_var.uniform_(0.5, 2.0)
    if not sconet._FUSED_CONV:
        pytest.skip("this torch has no fused oneDNN convolution ops")
    head = next(m for m in model.modules() if isinstance(m, sconet.SegmentationHead))
    z, h, w = 8, 16, 16
    x2d = torch.randn(1, z, h, w)
    with torch.no_grad():
        fused = head(x2d)
        monkeypatch.setattr(sconet, "_FUSED_CONV", False)
        plain = head(x2d)
        with torch.enable_grad():
            reference = head(x2d)   # the training path: NCDHW, no channels-last, no fusion
    assert fused.is_contiguous() and fused.shape == reference.shape
    assert torch.allclose(fused, reference, atol=1e-4, rtol=1e-4)
    assert torch.allclose(plain, reference, atol=1e-4, rtol=1e-4)


def test_ncdhw_copy_equals_contiguous():
    from occrwkv.models.common import channels_last_3d, ncdhw

    x = torch.randn(2, 5, 3, 4, 6)
    cl = channels_last_3d(x)
    assert cl.is_contiguous(memory_format=torch.channels_last_3d)
    assert torch.equal(ncdhw(cl), x) and ncdhw(cl).is_contiguous()
    one = torch.randn(1, 1, 3, 4, 5)
    assert torch.equal(channels_last_3d(one), one)
