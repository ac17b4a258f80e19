"""Optics and sensor: motion blur, lens glare, vignetting, auto exposure (time then gain), shot and read noise,
saturation clipping, sRGB gamma, 8-bit quantisation, optional Bayer GBRG mosaic.

Signal model (in units of the saturation level): x = L * S * t * g for scene radiance L, sensitivity S,
exposure time t and analogue gain g. Electrons n = x * FW / g (FW the full well), so shot noise has standard
deviation sqrt(x * g / FW) and read noise sigma_e * g / FW, plus ADC noise. The camera exposes for a mean
signal `target` but cannot exceed t_max and g_max: night frames stay dark and noisy, light sources saturate.
"""

from __future__ import annotations

import dataclasses
from functools import lru_cache

import cv2
import numpy as np

from adfa.town.lighting import Lights


@dataclasses.dataclass(frozen=True)
class SensorModel:
    sensitivity: float = 300.0  # signal per radiance-second at unit gain
    full_well: float = 6000.0   # electrons at saturation
    read_noise: float = 4.0     # electrons
    adc_noise: float = 0.0012   # in units of saturation
    target: float = 0.18        # mean linear signal auto exposure aims at
    t_min: float = 1e-4
    t_max: float = 0.05         # seconds: longest exposure at 10 Hz (night frames blur)
    g_max: float = 1.2
    blur_samples: int = 4
    glare: tuple[tuple[float, float], ...] = ((0.003, 0.5), (0.012, 0.04), (0.05, 0.01))  # (sigma / W, weight)

    def auto_exposure(self, radiance: np.ndarray) -> tuple[float, float]:
        """(exposure time, gain) for this frame's mean luminance."""
        lum = float(np.mean(radiance @ np.array([0.2126, 0.7152, 0.0722], np.float32)))
        need = self.target / max(lum, 1e-9)
        t = float(np.clip(need / self.sensitivity, self.t_min, self.t_max))
        g = float(np.clip(need / (self.sensitivity * t), 1.0, self.g_max))
        return t, g


@lru_cache(maxsize=8)
def _pixel_rays(size: tuple[int, int], k: tuple[float, float, float, float]):
    """Pixel coordinates u (1, W), v (H, 1) and normalised ray coordinates x = (u - cx) / fx, y = (v - cy) / fy."""
    h, w = size
    fx, fy, cx, cy = k
    u = np.arange(w, dtype=np.float32)[None, :]
    v = np.arange(h, dtype=np.float32)[:, None]
    return u, v, (u - np.float32(cx)) / np.float32(fx), (v - np.float32(cy)) / np.float32(fy)


def _k(K) -> tuple[float, float, float, float]:
    return float(K[0, 0]), float(K[1, 1]), float(K[0, 2]), float(K[1, 2])


def motion_blur(radiance, depth, K, t_c0_c1_pairs: list[np.ndarray]) -> np.ndarray:
    """Average of the frame warped to the poses along the exposure: `t_c0_c1_pairs` are 4x4 transforms from
    the frame's camera to the camera at each sub-exposure time (sky treated as infinitely far)."""
    fx, fy, cx, cy = _k(K)
    u, v, x, y = _pixel_rays(depth.shape, (fx, fy, cx, cy))
    z = np.where(depth > 0, depth, np.float32(1e6))
    acc = np.zeros_like(radiance)
    for t in t_c0_c1_pairs:
        inv = np.linalg.inv(t).astype(np.float32)  # maps frame-camera points into the sub-exposure camera
        r, tr = inv[:3, :3], inv[:3, 3]
        # q = z * (R @ ray) + t with ray = (x, y, 1): each component is separable in the pixel's row and column.
        qx, qy, qz = ((r[i, 0] * x + (r[i, 1] * y + r[i, 2])) * z + tr[i] for i in range(3))
        qz = np.maximum(qz, np.float32(1e-3))
        # The pixel sees at that time what the frame shows where the point came from: sample backwards.
        mu = 2 * u - (fx * qx / qz + cx)
        mv = 2 * v - (fy * qy / qz + cy)
        acc += cv2.remap(radiance, mu.astype(np.float32), mv.astype(np.float32), cv2.INTER_LINEAR,
                         borderMode=cv2.BORDER_REPLICATE)
    return acc / np.float32(len(t_c0_c1_pairs))


def _gaussian_rows(centres: np.ndarray, n: int, sigma: float) -> np.ndarray:
    """(S, n) samples of unit-sum Gaussians at the pixel centres 0..n-1; the sum runs over the whole line, so
    light spread beyond the image is lost (a dark border)."""
    reach = int(np.ceil(5 * sigma)) + 1
    x = np.arange(-reach, n + reach, dtype=np.float64)
    g = np.exp(-0.5 * ((x[None, :] - centres[:, None]) / sigma) ** 2)
    return (g[:, reach:reach + n] / g.sum(axis=1, keepdims=True)).astype(np.float32)


def add_glare(radiance, depth, K, t_world_camera, sources: Lights, model: SensorModel) -> np.ndarray:
    """Lens glare of visible light sources: each source's irradiance at the lens, I(w)/d^2, spread by a
    point-spread function of a sharp core and wide halos (the paper's saturated light spots). Each halo is a
    separable Gaussian, so all sources together are one small matrix product per halo and colour."""
    if not len(sources):
        return radiance
    h, w = depth.shape
    t_cw = np.linalg.inv(t_world_camera)
    p = sources.pos @ t_cw[:3, :3].T + t_cw[:3, 3]
    front = p[:, 2] > 0.5
    p, rgb, axis, shape, pos = p[front], sources.rgb[front], sources.dir[front], sources.shape[front], \
        sources.pos[front]
    if not len(p):
        return radiance
    u = K[0, 0] * p[:, 0] / p[:, 2] + K[0, 2]
    v = K[1, 1] * p[:, 1] / p[:, 2] + K[1, 2]
    inside = (u >= 0) & (u <= w - 1) & (v >= 0) & (v <= h - 1)
    iu, iv = np.rint(u).astype(int).clip(0, w - 1), np.rint(v).astype(int).clip(0, h - 1)
    d_hit = depth[iv, iu]
    visible = inside & ((d_hit == 0) | (d_hit > p[:, 2] - 0.6))
    if not visible.any():
        return radiance
    to_cam = t_world_camera[:3, 3] - pos[visible]
    dist2 = np.sum(to_cam**2, axis=1)
    wdir = to_cam / np.sqrt(dist2)[:, None]
    cos = np.clip(np.sum(wdir * axis[visible], axis=1), 0.0, 1.0)
    shape = shape[visible]
    lobe = shape[:, 1] + (1 - shape[:, 1]) * cos ** shape[:, 0]
    flux = rgb[visible] * (lobe / dist2 * K[0, 0] * K[1, 1])[:, None]  # radiance x pixel area
    out = radiance.copy()
    for sigma_w, weight in model.glare:
        sigma = max(sigma_w * w, 0.35)
        gy, gx = _gaussian_rows(v[visible], h, sigma), _gaussian_rows(u[visible], w, sigma)
        for c in range(3):
            out[..., c] += gy.T @ (gx * np.float32(weight) * flux[:, c:c + 1].astype(np.float32))
    return out


@lru_cache(maxsize=8)
def _vignetting(size: tuple[int, int], k: tuple[float, float, float, float]) -> np.ndarray:
    _, _, x, y = _pixel_rays(size, k)
    return (1.0 / (1.0 + x**2 + y**2)).astype(np.float32)[..., None]


def vignetting(size, K) -> np.ndarray:
    """cos^2 falloff of the off-axis angle (a lens with partial compensation); (H, W, 1), read-only."""
    out = _vignetting(tuple(size), _k(K))
    out.flags.writeable = False
    return out


def srgb_encode(x: np.ndarray) -> np.ndarray:
    x = np.clip(x, 0.0, 1.0)
    return np.where(x <= 0.0031308, 12.92 * x, 1.055 * np.power(x, 1 / 2.4) - 0.055)


def capture(radiance: np.ndarray, t: float, g: float, model: SensorModel, rng: np.random.Generator):
    """8-bit sRGB image with noise and clipping, and the noise-free sRGB image in [0, 1]."""
    x = radiance * np.float32(model.sensitivity * t * g)
    floor = (model.read_noise * g / model.full_well) ** 2 + model.adc_noise**2  # read and ADC variance
    var = np.maximum(x, 0.0) * np.float32(g / model.full_well) + np.float32(floor)  # + shot noise variance
    noise = rng.standard_normal(x.shape, dtype=np.float32)
    noisy = x + noise * np.sqrt(var)
    clean = srgb_encode(x)
    img = np.rint(srgb_encode(noisy) * np.float32(255.0)).astype(np.uint8)
    return img, clean.astype(np.float32, copy=False)


def bayer_gbrg(rgb: np.ndarray) -> np.ndarray:
    """Single-channel GBRG mosaic (RobotCar stereo): rows G B G B ... / R G R G ..."""
    out = np.empty(rgb.shape[:2], rgb.dtype)
    out[0::2, 0::2] = rgb[0::2, 0::2, 1]
    out[0::2, 1::2] = rgb[0::2, 1::2, 2]
    out[1::2, 0::2] = rgb[1::2, 0::2, 0]
    out[1::2, 1::2] = rgb[1::2, 1::2, 1]
    return out
