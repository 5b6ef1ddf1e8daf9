"""The ResNet-18 backbone written here: shapes, FiLM, torchvision-compatible weights."""

import pytest
import torch

from beast.models.resnet import ResNet18, load_resnet_weights


@pytest.mark.parametrize("norm", ["group", "batch"])
def test_feature_map_shape(norm):
    net = ResNet18(norm=norm).eval()
    assert net(torch.rand(2, 3, 64, 96)).shape == (2, 512, 2, 3)
    assert sum(p.numel() for p in net.parameters()) == pytest.approx(11.18e6, rel=0.01)  # ResNet-18 without fc


def test_film_starts_as_identity_and_conditions():
    plain, film = ResNet18(), ResNet18(film_dim=8)
    film.load_state_dict(plain.state_dict(), strict=False)
    x, cond = torch.rand(2, 3, 32, 32), torch.randn(2, 8)
    torch.testing.assert_close(film(x, cond), plain(x))
    for lin in film.film:
        torch.nn.init.normal_(lin.weight, std=0.1)
    assert not torch.allclose(film(x, cond), film(x, -cond))
    with pytest.raises(ValueError, match="cond"):
        film(x)


def test_loads_a_torchvision_style_state_dict(tmp_path):
    source = ResNet18(norm="batch")
    state = {**source.state_dict(), "fc.weight": torch.zeros(1000, 512), "fc.bias": torch.zeros(1000)}
    torch.save(state, tmp_path / "resnet18.pth")
    target = ResNet18(norm="batch")
    load_resnet_weights(target, tmp_path / "resnet18.pth")
    torch.testing.assert_close(target.conv1.weight, source.conv1.weight)
    torch.save({"conv1.weight": torch.zeros(64, 3, 7, 7)}, tmp_path / "partial.pth")
    with pytest.raises(ValueError, match="missing"):
        load_resnet_weights(target, tmp_path / "partial.pth")
    with pytest.raises(ValueError, match="norm"):
        ResNet18(norm="layer")
