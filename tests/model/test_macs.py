"""MAC count of the full network against the paper's Table 8 (502 G as the thop profiler counts)."""
from dmvsnet.model import DMVSNet
from dmvsnet.model.macs import count_macs


def test_full_model_macs_match_the_paper():
    model = DMVSNet().eval()
    thop = count_macs(model, 864, 1152, 5, convention="thop")
    assert abs(thop / 502e9 - 1) < 0.01  # paper: 502 G
    true = count_macs(model, 864, 1152, 5)
    assert 0.45 < true / thop < 0.55  # each transposed-conv MAC counted once, BatchNorm not at all
