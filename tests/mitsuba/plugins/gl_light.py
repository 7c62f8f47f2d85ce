"""`gl_light`: an OpenGL fixed-function light (point, spot or directional) as a Mitsuba emitter.

Source: OpenGL 2.1 specification, section 2.14.1 ("Lighting"), the terms att_i and spot_i, as
restated in tests/bridge/README.md.

Parameters (all in world space; colours are linear RGB):

  position        vector  xyz of the homogeneous light position (GL_POSITION)       (0, 0, 1)
  w               float   its w: 0 = directional, xyz then points toward the light  0
  ambient         vector  I_a (GL_AMBIENT)                                         (0, 0, 0)
  diffuse         vector  I_d (GL_DIFFUSE)                                         (1, 1, 1)
  specular        vector  I_s (GL_SPECULAR)                                        (1, 1, 1)
  attenuation     vector  (a, b, c) of 1 / (a + b d + c d^2); unused when w = 0    (1, 0, 0)
  spot_direction  vector  s, the spot axis (normalised here)                       (0, 0, -1)
  spot_cutoff_deg float   half-angle of the cone, in [0, 90], or 180 = no spot      180
  spot_exponent   float   e of the cos^e falloff                                    0
  far             float   directional only: distance at which sample_direction places
                          the light (only Mitsuba's own integrators need it)        1e6

For a surface point p the light gives (l = unit vector from p toward the light, d = distance):

  att  = 1 / (a + b d + c d^2)   if w != 0,   1 if w = 0
  spot = 1                        if cutoff = 180
         max(cos_phi, 0)^e        if cos_phi >= cos(cutoff)   (inclusive), cos_phi = (-l) . s
         0                        otherwise

gl_direct (the integrator written for this bridge) calls `incident(p)` and multiplies att*spot
by the light's three colours itself. For compatibility with Mitsuba's own integrators,
`sample_direction` returns the usual delta-light sample with weight att * spot * I_d (no pi:
gl_material's eval omits Lambert's 1/pi as well, so the product is GL's k_d I_d max(n.l, 0)).
"""

import math

import drjit as dr
import mitsuba as mi


def _vec(props, name, default):
    return [float(x) for x in (props.get(name) if name in props else default)]


class GLLight(mi.Emitter):
    def __init__(self, props):
        mi.Emitter.__init__(self, props)
        self.w = float(props.get('w', 0.0))
        xyz = _vec(props, 'position', (0.0, 0.0, 1.0))
        self.is_local = self.w != 0.0
        if self.is_local:
            self.position = [x / self.w for x in xyz]          # GL: the point xyz / w
        else:
            norm = math.sqrt(sum(x * x for x in xyz))
            if norm == 0.0:
                raise ValueError('gl_light: directional light with a zero direction')
            self.direction = [x / norm for x in xyz]
        self.ambient_rgb = _vec(props, 'ambient', (0.0, 0.0, 0.0))
        self.diffuse_rgb = _vec(props, 'diffuse', (1.0, 1.0, 1.0))
        self.specular_rgb = _vec(props, 'specular', (1.0, 1.0, 1.0))
        self.ambient = mi.Color3f(self.ambient_rgb)
        self.diffuse = mi.Color3f(self.diffuse_rgb)
        self.specular = mi.Color3f(self.specular_rgb)
        self.attenuation = _vec(props, 'attenuation', (1.0, 0.0, 0.0))
        s = _vec(props, 'spot_direction', (0.0, 0.0, -1.0))
        s_norm = math.sqrt(sum(x * x for x in s))
        self.spot_direction = [x / s_norm for x in s]
        self.cutoff_deg = float(props.get('spot_cutoff_deg', 180.0))
        if not (0.0 <= self.cutoff_deg <= 90.0 or self.cutoff_deg == 180.0):
            raise ValueError(f'gl_light: spot_cutoff_deg = {self.cutoff_deg}: must be in [0, 90] or 180')
        # cos(cutoff) is computed in double and rounded once, like a double-precision renderer's.
        self.cos_cutoff = math.cos(math.radians(self.cutoff_deg))
        self.spot_exponent = float(props.get('spot_exponent', 0.0))
        self.far = float(props.get('far', 1e6))
        self.m_flags = mi.EmitterFlags.DeltaPosition if self.is_local else mi.EmitterFlags.DeltaDirection

    def incident(self, p):
        """(l, dist, att * spot) at the world points p; dist is +inf for a directional light."""
        if self.is_local:
            to_light = mi.Point3f(self.position) - p
            dist = dr.norm(to_light)
            l = to_light / dist
            a, b, c = self.attenuation
            att = dr.rcp(a + b * dist + c * dist * dist)
        else:
            l = mi.Vector3f(self.direction)
            dist = mi.Float(dr.inf)
            att = mi.Float(1.0)
        if self.cutoff_deg == 180.0:
            return l, dist, att
        cos_phi = dr.dot(-l, mi.Vector3f(self.spot_direction))
        if self.spot_exponent == 0.0:
            falloff = mi.Float(1.0)                            # x^0 = 1, also for x = 0
        else:
            falloff = dr.power(dr.maximum(cos_phi, 0.0), self.spot_exponent)
        spot = dr.select(cos_phi >= self.cos_cutoff, falloff, 0.0)
        return l, dist, att * spot

    def sample_direction(self, it, sample, active=True):
        l, dist, factor = self.incident(it.p)
        ds = dr.zeros(mi.DirectionSample3f)
        finite_dist = dist if self.is_local else mi.Float(self.far)
        ds.p = it.p + l * finite_dist
        ds.n = -l
        ds.d = l
        ds.dist = finite_dist
        ds.pdf = 1.0
        ds.delta = True
        ds.emitter = mi.EmitterPtr(self)
        return ds, dr.select(active, self.diffuse * factor, 0.0)

    def pdf_direction(self, it, ds, active=True):
        return mi.Float(0.0)

    def eval_direction(self, it, ds, active=True):
        return self.sample_direction(it, mi.Point2f(0.5), active)[1]

    def eval(self, si, active=True):
        return mi.Color3f(0.0)                                  # a delta light is never hit

    def bbox(self):
        p = self.position if self.is_local else [0.0, 0.0, 0.0]
        return mi.ScalarBoundingBox3f(mi.ScalarPoint3f(p))

    def to_string(self):
        kind = 'directional' if not self.is_local else ('point' if self.cutoff_deg == 180.0 else 'spot')
        return f'GLLight[{kind}]'


def register():
    mi.register_emitter('gl_light', lambda props: GLLight(props))
