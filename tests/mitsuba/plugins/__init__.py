"""Mitsuba 3 plugins for the refshade cross-check: OpenGL 2.1 fixed-function lighting.

  gl_material  BSDF: GL's diffuse and Phong / Blinn-Phong specular terms, one- or two-sided
  gl_light     emitter: GL point / spot / directional light (cos^e spot, 1/(a+bd+cd^2))
  gl_direct    integrator: GL's whole equation at the primary hit, every light, optional shadows

Call `register()` after `mitsuba.set_variant(...)`: the classes subclass variant-specific types.
Each module is imported only then, for the same reason.
"""


def register():
    from . import gl_direct, gl_light, gl_material
    gl_material.register()
    gl_light.register()
    gl_direct.register()
