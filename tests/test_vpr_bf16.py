"""Descriptors under bf16 autocast (BaseExtractor.__call__): close to fp32 and the same top-1 retrieval."""

import pytest
import torch
import torch.nn.functional as F

from adfa.nets.resnet import ResNetEncoder
from baselines.vpr.netvlad import NetVLADModel
from vpr_night.extractors import BaseExtractor, Context

pytestmark = pytest.mark.usefixtures("one_thread")


class _Network(BaseExtractor):
    def __init__(self, network, precision_env: str, monkeypatch):
        monkeypatch.setenv("VPR_NIGHT_BF16", precision_env)
        super().__init__({"method": "test", "normalize": "l2"}, Context())
        self.network = network

    def features(self, images, domain):
        out = self.network(images)
        return out[-1] if isinstance(out, list) else out


def _places(n=12, size=(32, 64)):
    """n smooth random scenes (references) and each seen again with noise and another exposure (queries)."""
    gen = torch.Generator().manual_seed(0)
    refs = F.interpolate(torch.rand(n, 3, 8, 16, generator=gen), size, mode="bilinear", align_corners=False)
    queries = (0.8 * refs + 0.05 * torch.rand(refs.shape, generator=gen)).clamp(0, 1)
    return refs, queries


@pytest.mark.parametrize("network", [lambda: NetVLADModel(num_pcs=256), lambda: ResNetEncoder(18)],
                         ids=["nv", "resnet18-c5"])
def test_bf16_descriptors_are_close_to_fp32_and_retrieve_the_same_top1(network, monkeypatch):
    torch.manual_seed(0)
    net = network().eval()
    refs, queries = _places()
    fp32, bf16 = (_Network(net, env, monkeypatch) for env in ("0", "1"))
    assert (fp32.conf["precision"], bf16.conf["precision"]) == ("fp32", "bf16")  # and so in the cache key
    top1 = {}
    for name, extractor in (("fp32", fp32), ("bf16", bf16)):
        db, q = extractor(refs, "day"), extractor(queries, "night")
        assert db.dtype == torch.float32 and torch.allclose(db.norm(dim=1), torch.ones(len(db)))
        top1[name] = torch.cdist(q, db).argmin(1)
        if name == "fp32":
            descriptors = db
    # each bf16 descriptor lies far closer to its fp32 one than any two places lie to each other (random
    # NetVLAD descriptors are all within cosine 1e-5 of each other, so a fixed tolerance would say little)
    apart = torch.cdist(descriptors, descriptors) + torch.eye(len(db)) * 1e9
    assert (db - descriptors).norm(dim=1).max() < 0.2 * apart.min()
    assert torch.equal(top1["bf16"], top1["fp32"])
    assert (top1["fp32"] == torch.arange(len(refs))).float().mean() > 0.5  # a retrieval worth comparing
