"""The navigation encoder against hand-worked examples (NTT_METHOD.md section 3)."""

from __future__ import annotations

import math

import pytest
import torch

from ntt.model.planner.navigation_encoder import (
    NavigationEncoder,
    SubgraphLayer,
    ego_position,
    navigation_node_features,
)

# A 3-point path: d_1 = (3, 4), d_2 = (0, 6).
PATH = torch.tensor([[[0.0, 0.0], [3.0, 4.0], [3.0, 10.0]]])


def test_node_features_hand_worked():
    v = navigation_node_features(PATH)
    expected = torch.tensor([[[3.0, 4.0, 0.6, 0.8], [0.0, 6.0, 0.0, 1.0]]])
    torch.testing.assert_close(v, expected, atol=1e-6, rtol=0)


def test_node_features_heading_is_atan2_of_direction():
    path = torch.tensor([[[0.0, 0.0], [-1.0, 0.0], [-1.0, -2.0]]])  # west, then south
    v = navigation_node_features(path)[0]
    for i, h in enumerate([math.pi, -math.pi / 2]):
        assert v[i, 2].item() == pytest.approx(math.cos(h), abs=1e-6)
        assert v[i, 3].item() == pytest.approx(math.sin(h), abs=1e-6)


def test_subgraph_layer_hand_worked_identity_weights():
    layer = SubgraphLayer(4, 4)
    linear, norm = layer.g_n[0], layer.g_n[1]
    with torch.no_grad():
        linear.weight.copy_(torch.eye(4))
        linear.bias.zero_()
        norm.weight.fill_(1.0)
        norm.bias.zero_()
    out = layer(navigation_node_features(PATH))
    # By hand: v_1 = [3, 4, .6, .8] has mean 2.1, variance 2.09 -> ReLU(LN) = [0.62254, 1.31425, 0, 0];
    # v_2 = [0, 6, 0, 1]: mean 1.75, variance 6.1875 -> [0, 1.70856, 0, 0];
    # maxpool over the two nodes = [0.62254, 1.70856, 0, 0].
    pooled = [0.62254153, 1.70856291, 0.0, 0.0]
    expected = torch.tensor(
        [[[0.62254153, 1.31425434, 0.0, 0.0, *pooled], [0.0, 1.70856291, 0.0, 0.0, *pooled]]]
    )
    torch.testing.assert_close(out, expected, atol=1e-5, rtol=0)


def test_p_is_maxpool_of_second_layer_plus_g_e():
    torch.manual_seed(0)
    enc = NavigationEncoder(16, p_ego="path_start", position_scale=30.0)
    path = torch.cumsum(torch.randn(3, 11, 2), dim=1)
    f2 = enc.layers[1](enc.layers[0](navigation_node_features(path)))
    expected = f2.max(dim=1).values + enc.g_e(-path[:, 0] / 30.0)
    torch.testing.assert_close(enc(path), expected)
    assert f2.shape == (3, 10, 16)


def test_translation_changes_p_only_through_g_e():
    # Node features are differences, so shifting the path moves P by g_e(new p_ego) - g_e(old p_ego).
    torch.manual_seed(1)
    enc = NavigationEncoder(8)
    path = torch.cumsum(torch.randn(2, 11, 2), dim=1)
    shift = torch.tensor([2.0, -3.0])
    delta = enc(path + shift) - enc(path)
    expected = enc.g_e(-(path[:, 0] + shift) / 30.0) - enc.g_e(-path[:, 0] / 30.0)
    torch.testing.assert_close(delta, expected, atol=1e-5, rtol=0)


def test_origin_p_ego_is_translation_invariant():
    torch.manual_seed(2)
    enc = NavigationEncoder(8, p_ego="origin")
    path = torch.cumsum(torch.randn(2, 11, 2), dim=1)
    torch.testing.assert_close(enc(path + 5.0), enc(path))
    torch.testing.assert_close(ego_position(path, "origin"), torch.zeros(2, 2))
    torch.testing.assert_close(ego_position(path, "path_start"), -path[:, 0])


def test_bad_arguments_raise():
    with pytest.raises(ValueError, match="p_ego"):
        NavigationEncoder(8, p_ego="nowhere")
    with pytest.raises(ValueError, match="even"):
        NavigationEncoder(7)
    with pytest.raises(ValueError, match="nav_path"):
        navigation_node_features(torch.zeros(2, 1, 2))
