"""Render a flat, thick slab of an exported material with Mitsuba 3 under a distant light (shared by
tests/outputs/test_mitsuba_export.py and benchmarks/bench_export.py).

The slab is 2000 x 2000 x 60 (scene units: mm) with its top face at z = 0, seen by an orthographic camera of a
0.5 mm x 0.5 mm window at its centre along the view direction; a directional emitter of unit irradiance
(normal to its direction) lights it at the incidence angle. The reflectance factor is pi L / (E cos theta_i).
"""

from __future__ import annotations

import math
import os

import numpy as np


def slab_scene_xml(
    materials_xml: str,
    material: str,
    *,
    kind: str = "medium",
    incidence_deg: float = 45.0,
    view_deg: float = 0.0,
    spp: int = 64,
    size: int = 8,
    thickness_mm: float = 60.0,
    rgb: bool = True,
) -> str:
    """A scene XML that includes ``materials_xml`` and puts ``material`` (an id prefix) on the slab."""
    ti = math.radians(incidence_deg)
    to = math.radians(view_deg)
    d = (-math.sin(ti), 0.0, -math.cos(ti))
    # camera along the view direction (azimuth 180: on the other side of the light)
    cam = (-math.sin(to) * 10.0, 0.0, math.cos(to) * 10.0)
    if kind == "medium":
        shape_mat = f'<ref id="{material}_boundary"/><ref name="interior" id="{material}_medium"/>'
    else:
        shape_mat = f'<ref id="{material}_plastic"/>'
    irr = '<rgb name="irradiance" value="1"/>' if rgb else '<spectrum name="irradiance" value="1"/>'
    h = thickness_mm / 2.0
    return f"""<scene version="3.0.0">
  <include filename="{os.path.abspath(materials_xml)}"/>
  <integrator type="volpath"><integer name="max_depth" value="-1"/><integer name="rr_depth" value="100000"/></integrator>
  <sensor type="orthographic">
    <transform name="to_world">
      <scale x="0.25" y="0.25"/>
      <lookat origin="{cam[0]}, {cam[1]}, {cam[2]}" target="0, 0, 0" up="0, 1, 0"/>
    </transform>
    <sampler type="independent"><integer name="sample_count" value="{spp}"/></sampler>
    <film type="hdrfilm"><integer name="width" value="{size}"/><integer name="height" value="{size}"/>
      <string name="pixel_format" value="rgb"/><rfilter type="box"/></film>
  </sensor>
  <emitter type="directional"><vector name="direction" x="{d[0]}" y="{d[1]}" z="{d[2]}"/>{irr}</emitter>
  <shape type="cube">
    <transform name="to_world"><scale x="1000" y="1000" z="{h}"/><translate z="{-h}"/></transform>
    {shape_mat}
  </shape>
</scene>
"""


def render_reflectance_factor(scene_xml: str, incidence_deg: float, seed: int = 0):
    """(mean, standard error) per RGB channel of the reflectance factor over the film's pixels."""
    import mitsuba as mi

    scene = mi.load_string(scene_xml)
    img = np.asarray(mi.render(scene, seed=seed), dtype=np.float64)[..., :3].reshape(-1, 3)
    rf = math.pi * img / math.cos(math.radians(incidence_deg))
    return rf.mean(axis=0), rf.std(axis=0, ddof=1) / math.sqrt(rf.shape[0])
