"""Baselines for place recognition: VGG16 / NetVLAD / WPCA, ResNet50 (Obj-C5), RefineNet-101 (Sem-C5).

Weights are state_dicts the tests make with the real key names; nothing is downloaded."""

import numpy as np
import pytest
import torch
import torch.nn.functional as F

from adfa.core.errors import UserError
from baselines.vpr.netvlad import NetVLAD, NetVLADModel, load_patchnetvlad
from baselines.vpr.obj_c5 import resnet50_encoder
from baselines.vpr.refinenet import resnet101_encoder
from baselines.vpr.vgg import VGG16Conv5, load_vgg16_weights

pytestmark = pytest.mark.usefixtures("one_thread")
CONV_INDICES = [0, 2, 5, 7, 10, 12, 14, 17, 19, 21, 24, 26, 28]


def test_vgg16_loads_torchvision_keys_and_stops_at_conv5_3(tmp_path):
    model = VGG16Conv5()
    state = {k: torch.randn_like(v) * 0.01 for k, v in model.state_dict().items()}
    assert sorted({int(k.split(".")[1]) for k in state}) == CONV_INDICES
    state["classifier.0.weight"] = torch.zeros(4096, 25088)   # torchvision's head is ignored
    torch.save(state, tmp_path / "vgg16.pth")
    load_vgg16_weights(model, tmp_path / "vgg16.pth")
    assert torch.equal(model.features[28].weight, state["features.28.weight"])
    out = model(torch.rand(1, 3, 32, 64))
    assert out.shape == (1, 512, 2, 4) and (out < 0).any()       # conv5_3 before its ReLU
    del state["features.28.bias"]
    torch.save(state, tmp_path / "bad.pth")
    with pytest.raises(UserError, match="(?s)bad.pth: does not fit VGG16.*features.28.bias"):
        load_vgg16_weights(model, tmp_path / "bad.pth")


def _vlad_reference(x, centroids, conv):
    """NetVLAD eq. (4) with explicit loops over clusters and locations."""
    x = F.normalize(x, dim=1).flatten(2)[0]              # (C, L)
    a = F.softmax(torch.einsum("kc,cl->kl", conv, x), 0)  # (K, L)
    v = torch.stack([sum(a[k, i] * (x[:, i] - centroids[k]) for i in range(x.shape[1]))
                     for k in range(len(centroids))])
    return F.normalize(F.normalize(v, dim=1).flatten(), dim=0)


def test_netvlad_matches_the_definition_and_clusters_initialise_assignment():
    torch.manual_seed(0)
    pool = NetVLAD(num_clusters=4, dim=8)
    x = torch.randn(1, 8, 3, 5)
    ref = _vlad_reference(x, pool.centroids.detach(), pool.conv.weight.detach()[:, :, 0, 0])
    assert torch.allclose(pool(x)[0], ref, atol=1e-5)
    rng = np.random.default_rng(0)
    centroids = rng.normal(size=(4, 8)).astype(np.float32)
    descs = centroids[rng.integers(0, 4, 200)] + 0.1 * rng.normal(size=(200, 8)).astype(np.float32)
    descs /= np.linalg.norm(descs, axis=1, keepdims=True)
    pool.init_from_clusters(centroids, descs)
    soft = F.softmax(pool.conv(torch.from_numpy(centroids)[:, :, None, None]).flatten(1), dim=1)
    assert (soft.argmax(1) == torch.arange(4)).all() and soft.diagonal().min() > 0.9


def test_patchnetvlad_checkpoint_loads_with_its_key_names(tmp_path):
    torch.manual_seed(0)
    source = NetVLADModel(num_clusters=64, num_pcs=16)
    state = source.state_dict()
    expected = {f"encoder.{i}.{p}" for i in CONV_INDICES for p in ("weight", "bias")}
    assert set(state) == expected | {"pool.centroids", "pool.conv.weight", "WPCA.0.weight", "WPCA.0.bias"}
    torch.save({"num_pcs": 16, "state_dict": state}, tmp_path / "mapillary_WPCA16.pth.tar")
    loaded = load_patchnetvlad(tmp_path / "mapillary_WPCA16.pth.tar")
    images = torch.rand(2, 3, 32, 48)
    with torch.no_grad():
        out = loaded(images)
        assert out.shape == (2, 16) and torch.allclose(out, source(images))
        assert torch.allclose(out.norm(dim=1), torch.ones(2))
    torch.save({"epoch": 3}, tmp_path / "other.pth.tar")
    with pytest.raises(UserError, match="other.pth.tar: not a Patch-NetVLAD checkpoint"):
        load_patchnetvlad(tmp_path / "other.pth.tar")


def test_wpca_whitens_the_training_vlads():
    model = NetVLADModel(num_clusters=2, num_pcs=None)       # 1024-d VLAD
    rng = np.random.default_rng(0)
    vlads = (rng.normal(size=(50, 1024)) * np.linspace(3, 0.1, 1024)).astype(np.float32)
    assert model.set_wpca(vlads, num_pcs=4096) == 49           # rank-limited by 50 samples
    conv = model.WPCA[0]
    proj = torch.from_numpy(vlads) @ conv.weight[:, :, 0, 0].T + conv.bias
    cov = np.cov(proj.detach().numpy().astype(np.float64), rowvar=False)
    assert np.allclose(cov, np.eye(49), atol=1e-3)


def test_resnet50_loads_torchvision_weights(tmp_path):
    torch.manual_seed(0)
    random_init, source = resnet50_encoder()
    assert source == "random init"
    state = {k: torch.randn_like(v) * 0.05 if v.ndim == 4 else v
             for k, v in random_init.state_dict().items()}
    state["fc.weight"], state["fc.bias"] = torch.zeros(1000, 2048), torch.zeros(1000)
    torch.save(state, tmp_path / "resnet50-0676ba61.pth")
    encoder, source = resnet50_encoder(tmp_path / "resnet50-0676ba61.pth")
    assert source == "torchvision file resnet50-0676ba61.pth"
    assert torch.equal(encoder.layer4[2].conv3.weight, state["layer4.2.conv3.weight"])
    assert encoder(torch.rand(1, 3, 32, 32))[-1].shape == (1, 2048, 1, 1)


def test_refinenet_encoder_from_light_weight_refinenet_checkpoint(tmp_path):
    torch.manual_seed(0)
    reference, _ = resnet101_encoder()
    encoder_state = {k: torch.randn_like(v) * 0.02 if v.ndim == 4 else v
                     for k, v in reference.state_dict().items()}
    decoder = {"p_ims1d2_outl1_dimred.weight": torch.zeros(512, 2048, 1, 1),
               "mflow_conv_g1_pool.0.1_outvar_dimred.weight": torch.zeros(512, 512, 3, 3),
               "clf_conv.weight": torch.zeros(21, 256, 3, 3), "clf_conv.bias": torch.zeros(21)}
    lw = {f"module.{k}": v for k, v in {**encoder_state, **decoder}.items()}   # DataParallel-saved
    torch.save({"segmenter": lw, "epoch": 7}, tmp_path / "rf_lw101_voc.pth")
    encoder, source = resnet101_encoder(tmp_path / "rf_lw101_voc.pth")
    assert source == "light-weight-refinenet file rf_lw101_voc.pth"
    reference.load_state_dict(encoder_state)
    x = torch.rand(1, 3, 32, 32)
    with torch.no_grad():
        assert torch.allclose(encoder(x)[-1], reference.eval()(x)[-1])
    torch.save({k: v for k, v in encoder_state.items() if not k.startswith("layer4.")}, tmp_path / "cut.pth")
    with pytest.raises(UserError, match="(?s)cut.pth: does not fit a ResNet101 encoder.*layer4"):
        resnet101_encoder(tmp_path / "cut.pth")


def test_random_init_vgg16_keeps_images_apart():
    # torch's default conv init collapses conv5_3 to one direction for every image (cosine 1.0000); He init not
    torch.manual_seed(0)
    model = VGG16Conv5().eval()
    with torch.no_grad():
        out = model(torch.rand(3, 3, 64, 128))
    unit = F.normalize(out.flatten(1), dim=1)
    assert (unit @ unit.T)[0, 1:].max() < 0.999
    assert out.std() > 0.05  # the activations do not vanish through the 13 layers
