"""Optics and sensor: motion blur, lens glare, vignetting, auto exposure (time then gain), shot and read noise,
saturation clipping, sRGB gamma, 8-bit quantisation, optional Bayer GBRG mosaic.

Signal model (in units of the saturation level): x = L * S * t * g for scene radiance L, sensitivity S,
exposure time t and analogue gain g. Electrons n = x * FW / g (FW the full well), so shot noise has standard
deviation sqrt(x * g / FW) and read noise sigma_e * g / FW, plus ADC noise. The camera exposes for a mean
signal `target` but cannot exceed t_max and g_max: night frames stay dark and noisy, light sources saturate.
"""

from __future__ import annotations

import dataclasses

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


def motion_blur(radiance, depth, K, t_c0_c1_pairs: list[np.ndarray]) -> np.ndarray:
    """Average of the frame warped to the poses along the exposure: `t_c0_c1_pairs` are 4x4 transforms from
    the frame's camera to the camera at each sub-exposure time (sky treated as infinitely far)."""
    h, w = depth.shape
    u, v = np.meshgrid(np.arange(w, dtype=np.float32), np.arange(h, dtype=np.float32))
    rays = np.stack([(u - K[0, 2]) / K[0, 0], (v - K[1, 2]) / K[1, 1], np.ones_like(u)], axis=-1)
    z = np.where(depth > 0, depth, np.float32(1e6))[..., None]
    pts = (rays * z).astype(np.float32)
    acc = np.zeros_like(radiance)
    for t in t_c0_c1_pairs:
        inv = np.linalg.inv(t).astype(np.float32)  # maps frame-camera points into the sub-exposure camera
        q = pts @ inv[:3, :3].T + inv[:3, 3]
        qz = np.maximum(q[..., 2], 1e-3)
        pu = K[0, 0] * q[..., 0] / qz + K[0, 2]
        pv = K[1, 1] * q[..., 1] / qz + K[1, 2]
        # The pixel sees at that time what the frame shows where the point came from: sample backwards.
        mu = (2 * u - pu).astype(np.float32)
        mv = (2 * v - pv).astype(np.float32)
        acc += cv2.remap(radiance, mu, mv, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
    return acc / len(t_c0_c1_pairs)


def add_glare(radiance, depth, K, t_world_camera, sources: Lights, model: SensorModel) -> np.ndarray:
    """Lens glare of visible light sources: each source's irradiance at the lens, I(w)/d^2, spread by a
    point-spread function of a sharp core and wide halos (the paper's saturated light spots)."""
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
    to_cam = t_world_camera[:3, 3] - pos
    dist2 = np.sum(to_cam**2, axis=1)
    wdir = to_cam / np.sqrt(dist2)[:, None]
    cos = np.clip(np.sum(wdir * axis, axis=1), 0.0, 1.0)
    lobe = shape[:, 1] + (1 - shape[:, 1]) * cos ** shape[:, 0]
    flux = rgb * (lobe / dist2 * K[0, 0] * K[1, 1])[:, None]  # radiance x pixel area
    impulses = np.zeros((h, w, 3), np.float32)
    for k in np.nonzero(visible)[0]:  # bilinear splat of each source
        x0, y0 = int(np.floor(u[k])), int(np.floor(v[k]))
        fx, fy = u[k] - x0, v[k] - y0
        for dx, dy, wt in ((0, 0, (1 - fx) * (1 - fy)), (1, 0, fx * (1 - fy)), (0, 1, (1 - fx) * fy), (1, 1, fx * fy)):
            if 0 <= x0 + dx < w and 0 <= y0 + dy < h:
                impulses[y0 + dy, x0 + dx] += flux[k] * wt
    out = radiance.copy()
    for sigma_w, weight in model.glare:
        sigma = max(sigma_w * w, 0.35)
        out += weight * cv2.GaussianBlur(impulses, (0, 0), sigma, borderType=cv2.BORDER_CONSTANT)
    return out


def vignetting(size, K) -> np.ndarray:
    """cos^2 falloff of the off-axis angle (a lens with partial compensation)."""
    h, w = size
    u, v = np.meshgrid(np.arange(w), np.arange(h))
    r2 = ((u - K[0, 2]) / K[0, 0]) ** 2 + ((v - K[1, 2]) / K[1, 1]) ** 2
    return (1.0 / (1.0 + r2)).astype(np.float32)[..., None]


def srgb_encode(x: np.ndarray) -> np.ndarray:
    x = np.clip(x, 0.0, 1.0)
    return np.where(x <= 0.0031308, 12.92 * x, 1.055 * np.power(x, 1 / 2.4) - 0.055)


def capture(radiance: np.ndarray, t: float, g: float, model: SensorModel, rng: np.random.Generator):
    """8-bit sRGB image with noise and clipping, and the noise-free sRGB image in [0, 1]."""
    x = radiance * np.float32(model.sensitivity * t * g)
    shot = np.sqrt(np.maximum(x, 0.0) * (g / model.full_well))
    read = model.read_noise * g / model.full_well
    noise = rng.standard_normal(x.shape, dtype=np.float32)
    noisy = x + noise * np.sqrt(shot**2 + read**2 + model.adc_noise**2).astype(np.float32)
    clean = srgb_encode(x)
    img = np.rint(srgb_encode(noisy) * 255.0).astype(np.uint8)
    return img, clean.astype(np.float32)


def bayer_gbrg(rgb: np.ndarray) -> np.ndarray:
    """Single-channel GBRG mosaic (RobotCar stereo): rows G B G B ... / R G R G ..."""
    out = np.empty(rgb.shape[:2], rgb.dtype)
    out[0::2, 0::2] = rgb[0::2, 0::2, 1]
    out[0::2, 1::2] = rgb[0::2, 1::2, 2]
    out[1::2, 0::2] = rgb[1::2, 0::2, 0]
    out[1::2, 1::2] = rgb[1::2, 1::2, 1]
    return out
