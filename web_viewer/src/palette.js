// The blood's two palettes, per vertex from its hardening h (0 fresh ... 1 congealed): the
// realistic one (as bleedsim's exports: bright red drying to dark brown-red) and the paper's
// hardening map (fig. 4a: fresh blood translucent red, scab opaque blue, linear in between).
// Colours are sRGB; alpha is the vertex's opacity.

export const PALETTES = ['realistic', 'hardening'];

/** Writes RGBA for each hardening value into `out` (Float32Array of 4 × count), linear RGB. */
export function paint(palette, hardening, out) {
  for (let i = 0; i < hardening.length; ++i) {
    const t = Math.min(1, Math.max(0, hardening[i]));
    let r, g, b, a;
    if (palette === 'hardening') {
      r = 1 - t; g = 0; b = t; a = 0.45 + 0.55 * t;
    } else {
      r = 0.75 * (1 - t) + 0.30 * t; g = 0.06 * (1 - t) + 0.09 * t; b = 0.07; a = 0.93 + 0.07 * t;
    }
    out[4 * i] = toLinear(r);
    out[4 * i + 1] = toLinear(g);
    out[4 * i + 2] = toLinear(b);
    out[4 * i + 3] = a;
  }
  return out;
}

function toLinear(c) {
  return c <= 0.04045 ? c / 12.92 : Math.pow((c + 0.055) / 1.055, 2.4);
}
