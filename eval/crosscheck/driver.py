#!/usr/bin/env python3
"""Mitsuba 3 side of `tofpipe crosscheck`.

Reads the scene spec written by tofpipe (spec.json: meshes as PLY per albedo,
pinhole camera, point emitter, renders to do) and writes each render as raw
little-endian float32 (row-major, height x width x channels) into the output
folder, with mitsuba.json listing files, shapes, samples and timings.

Renders (names as in the spec):
  depth    aov integrator "dd.y:depth": distance along the pixel-centre ray
  direct   direct integrator, one ray per pixel centre: radiance
  phasor   transient_path + phasor_hdr_film at the modulation frequency:
           channels (re, im, dc) of sum a exp(-i 2 pi f L / c), L = whole
           optical path; `max_depth` as Mitsuba counts it (2 = direct only,
           3 = one indirect bounce, -1 = unlimited); `passes` independent
           passes of `spp` samples each (seeds differ), each written apart
           so that tofpipe can estimate the noise; a pass of more than
           MAX_CALL_SPP samples is the mean of several render calls.
           `warm_up`: one untimed call first (timing measurements);
           `with_direct`: also the direct light alone (max_depth 2) with the
           same seeds, written as <name>_direct_<pass>.f32 (see
           render_passes).

Usage: driver.py SPEC_JSON OUT_DIR
"""
import json
import math
import os
import sys
import time

import numpy as np
import mitsuba as mi

mi.set_variant("llvm_ad_mono")
import mitransient  # noqa: E402,F401  (registers transient_path, phasor_hdr_film)

C = 299_792_458.0


def sensor(spec, film, sampler):
    cam = spec["camera"]
    return {
        "type": "perspective",
        "fov": cam["fov_x_deg"],
        "fov_axis": "x",
        "principal_point_offset_x": cam["principal_point_offset"][0],
        "principal_point_offset_y": cam["principal_point_offset"][1],
        "near_clip": 1e-6,
        "far_clip": 1e4,
        "to_world": mi.ScalarTransform4f(cam["to_world"]),
        "film": film,
        "sampler": sampler,
    }


def scene_dict(spec, integrator, film, sampler):
    d = {"type": "scene", "integrator": integrator, "sensor": sensor(spec, film, sampler)}
    em = spec["emitter"]
    d["light"] = {"type": "point", "position": em["position"], "intensity": {"type": "uniform", "value": em["intensity"]}}
    for k, m in enumerate(spec["meshes"]):
        d[f"mesh{k}"] = {
            "type": "ply",
            "filename": m["file"],
            # The facets' own normals, as tofpipe's triangles use: no
            # smoothing across facets.
            "face_normals": True,
            "bsdf": {"type": "twosided", "bsdf": {"type": "diffuse", "reflectance": {"type": "uniform", "value": m["albedo"]}}},
        }
    return d


def hdr(spec):
    cam = spec["camera"]
    return {"type": "hdrfilm", "width": cam["width"], "height": cam["height"], "pixel_format": "luminance", "rfilter": {"type": "box"}}


def centre_sampler():
    # One sample per pixel at the pixel centre (x + 0.5 in Mitsuba's pixel
    # coordinates, which is tofpipe's integer pixel centre).
    return {"type": "stratified", "sample_count": 1, "jitter": False}


def render_depth(spec):
    s = mi.load_dict(scene_dict(spec, {"type": "aov", "aovs": "dd.y:depth"}, hdr(spec), centre_sampler()))
    img = np.array(mi.render(s, spp=1))
    return img[..., -1:]


def render_direct(spec):
    s = mi.load_dict(scene_dict(spec, {"type": "direct", "emitter_samples": 1, "bsdf_samples": 0}, hdr(spec), centre_sampler()))
    img = np.array(mi.render(s, spp=1))
    return img[..., :1]


# Largest number of samples per pixel in one render call (memory: one call
# holds width x height x spp paths).
MAX_CALL_SPP = 512


def phasor_scene(spec, r, call_spp):
    cam = spec["camera"]
    f = spec["modulation_hz"]
    film = {
        "type": "phasor_hdr_film",
        "width": cam["width"],
        "height": cam["height"],
        # Three bins of c / (3 f): the FFT frequencies are exactly {0, f/c}.
        "temporal_bins": 3,
        "bin_width_opl": C / (3.0 * f),
        "start_opl": 0.0,
        "wl_mean": C / f,
        "wl_sigma": 1e6,
        "rfilter": {"type": "box"},
    }
    if r.get("sampler") == "grid":
        n = int(round(math.sqrt(call_spp)))
        sampler = {"type": "stratified", "sample_count": n * n, "jitter": False}
    else:
        sampler = {"type": "independent", "sample_count": call_spp}
    integ = {"type": "transient_path", "max_depth": r["max_depth"], "camera_unwarp": False}
    if r["max_depth"] < 0:
        integ["rr_depth"] = r.get("rr_depth", 5)
    return mi.load_dict(scene_dict(spec, integ, film, sampler))


def render_phasor(spec, s, call_spp, seed):
    """One render call: (re, im, dc) per pixel, and the seconds of the call."""
    f = spec["modulation_hz"]
    t0 = time.perf_counter()
    # render() returns (steady, phasors); phasors: (H, W, n_freq, 2).
    _steady, ph = mi.render(s, spp=call_spp, seed=seed)
    ph = np.array(ph)
    dt = time.perf_counter() - t0
    freqs = np.array(s.sensors()[0].film().frequencies).ravel()
    k = int(np.argmax(np.abs(freqs)))
    want = f / C
    if abs(freqs[k] - want) > 1e-6 * want:
        raise SystemExit(f"phasor film frequencies {freqs}, want {want}")
    dc = ph[:, :, int(np.argmin(np.abs(freqs))), 0]
    return np.stack([ph[:, :, k, 0], ph[:, :, k, 1], dc], axis=-1), dt


def render_passes(spec, r, cache):
    """`passes` independent estimates of `spp` samples each; an estimate
    over MAX_CALL_SPP is the mean of calls of equal size. Seeds: from the
    entry's `seed`, the pass and the call. Returns the images and each
    pass's seconds inside mi.render (with `warm_up`, scene loading and
    kernel compilation are excluded by an untimed call first).

    With `with_direct`, each call is repeated with max_depth 2 (direct light
    only) and the same seed, hence the same camera rays: the difference of
    the two is the indirect light alone, without the noise of where in the
    pixel the samples fell. These direct-only images are cached by (spp,
    seed), so entries that share seeds share them."""
    spp = r["spp"]
    calls = 1 if r.get("sampler") == "grid" else -(-spp // MAX_CALL_SPP)
    call_spp = spp // calls
    if call_spp * calls != spp:
        raise SystemExit(f"{r['name']}: spp {spp} is not a multiple of {calls} calls")
    s = phasor_scene(spec, r, call_spp)
    sd = phasor_scene(spec, dict(r, max_depth=2), call_spp) if r.get("with_direct") else None
    base = r.get("seed", 0) * 100_000
    if r.get("warm_up", False):
        render_phasor(spec, s, call_spp, seed=base + 99_999)
        if sd is not None:
            render_phasor(spec, sd, call_spp, seed=base + 99_999)
    imgs, times, dimgs, dtimes, keys = [], [], [], [], []
    for p in range(r.get("passes", 1)):
        keys.append((call_spp, calls, base + p * 100))
        acc, dacc, sec, dsec = 0.0, 0.0, 0.0, 0.0
        for c in range(calls):
            seed = base + p * 100 + c
            img, dt = render_phasor(spec, s, call_spp, seed=seed)
            acc, sec = acc + img, sec + dt
            if sd is not None:
                key = (call_spp, seed)
                if key not in cache:
                    cache[key] = render_phasor(spec, sd, call_spp, seed=seed)
                dacc, dsec = dacc + cache[key][0], dsec + cache[key][1]
        imgs.append(acc / calls)
        times.append(sec)
        dimgs.append(dacc / calls)
        dtimes.append(dsec)
    return imgs, times, (dimgs, dtimes, keys) if sd is not None else None


def write_atomic(path, data):
    """Writes to a temporary name beside `path`, then renames it into place."""
    tmp = f"{path}.{os.getpid()}.tmp"
    with open(tmp, "wb") as fh:
        fh.write(data)
    os.replace(tmp, path)


def main():
    spec_path, out_dir = sys.argv[1], sys.argv[2]
    with open(spec_path) as fh:
        spec = json.load(fh)
    base = os.path.dirname(os.path.abspath(spec_path))
    for m in spec["meshes"]:
        m["file"] = os.path.join(base, m["file"])
    os.makedirs(out_dir, exist_ok=True)
    index = {"mitsuba": mi.__version__, "variant": mi.variant(), "renders": []}
    cache = {}
    written = {}

    def write(name, img):
        write_atomic(os.path.join(out_dir, name), np.ascontiguousarray(img, dtype="<f4").tobytes())
        return name

    for r in spec["renders"]:
        t0 = time.perf_counter()
        times, direct = [], None
        if r["kind"] == "depth":
            imgs = [render_depth(spec)]
        elif r["kind"] == "direct":
            imgs = [render_direct(spec)]
        elif r["kind"] == "phasor":
            imgs, times, direct = render_passes(spec, r, cache)
        else:
            raise SystemExit(f"unknown render kind {r['kind']}")
        entry = dict(r)
        entry["files"] = [write(f"{r['name']}_{p}.f32", img) for p, img in enumerate(imgs)]
        if direct is not None:
            # Shared direct-only images are written once.
            names = []
            for p, (img, key) in enumerate(zip(direct[0], direct[2])):
                if key not in written:
                    written[key] = write(f"{r['name']}_direct_{p}.f32", img)
                names.append(written[key])
            entry["direct_files"] = names
            entry["direct_pass_seconds"] = direct[1]
        entry.update({"shape": list(imgs[0].shape), "seconds": time.perf_counter() - t0, "pass_seconds": times, "load_average": list(os.getloadavg())})
        index["renders"].append(entry)
        print(f"mitsuba {r['name']}: {entry['seconds']:.2f} s", file=sys.stderr, flush=True)
    write_atomic(os.path.join(out_dir, "mitsuba.json"), json.dumps(index, indent=1).encode())


if __name__ == "__main__":
    main()
