"""Backprojection, projection and pose parameterisation."""

import torch
import torch.nn.functional as F

from adfa.geometry.view_synthesis import (
    backproject,
    project,
    rotation_from_axisangle,
    skew,
    transformation_from_parameters,
)


def _intrinsics(b, h, w):
    K = torch.tensor([[0.6 * w, 0, 0.5 * w, 0], [0, 1.2 * h, 0.45 * h, 0], [0, 0, 1, 0], [0, 0, 0, 1.0]])
    K = K.expand(b, 4, 4).clone()
    return K, torch.linalg.inv(K)


def test_rodrigues_matches_matrix_exponential_and_has_finite_gradient_at_zero():
    v = torch.tensor([[0.3, -0.2, 0.5], [1e-4, 0, 0], [0, 2.5, 0.1]], dtype=torch.float64)
    torch.testing.assert_close(rotation_from_axisangle(v), torch.linalg.matrix_exp(skew(v)))
    zero = torch.zeros(1, 3, requires_grad=True)
    rotation_from_axisangle(zero).sum().backward()
    assert torch.isfinite(zero.grad).all()
    torch.testing.assert_close(rotation_from_axisangle(zero.detach()), torch.eye(3).unsqueeze(0))


def test_inverted_transformation_is_the_inverse():
    aa, t = torch.tensor([[0.1, 0.4, -0.3]]), torch.tensor([[1.0, -2.0, 0.5]])
    fwd = transformation_from_parameters(aa, t)
    inv = transformation_from_parameters(aa, t, invert=True)
    torch.testing.assert_close(inv @ fwd, torch.eye(4).unsqueeze(0), atol=1e-6, rtol=0)
    torch.testing.assert_close(fwd[0, :3, 3], t[0])


def test_identity_pose_reproduces_the_image():
    b, h, w = 2, 12, 16
    K, inv_K = _intrinsics(b, h, w)
    depth = torch.rand(b, 1, h, w) * 10 + 1
    grid = project(backproject(depth, inv_K), K, torch.eye(4).expand(b, 4, 4), h, w)
    image = torch.rand(b, 3, h, w)
    warped = F.grid_sample(image, grid, padding_mode="border", align_corners=True)
    torch.testing.assert_close(warped, image, atol=1e-4, rtol=0)


def test_sideways_motion_shifts_a_plane_by_f_t_over_z():
    b, h, w, z = 1, 10, 20, 4.0
    K, inv_K = _intrinsics(b, h, w)
    fx = K[0, 0, 0].item()
    tx = 2 * z / fx  # moving the camera by tx along x moves the points by -tx: two pixels to the left
    T = transformation_from_parameters(torch.zeros(1, 3), torch.tensor([[-tx, 0, 0]]))
    grid = project(backproject(torch.full((b, 1, h, w), z), inv_K), K, T, h, w)
    pix_x = (grid[..., 0] + 1) * (w - 1) / 2
    torch.testing.assert_close(pix_x, torch.arange(w).float().expand(b, h, w) - 2, atol=1e-4, rtol=0)
