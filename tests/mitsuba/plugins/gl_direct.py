"""`gl_direct`: OpenGL's local illumination at the primary hit, summed over every light.

Source: OpenGL 2.1 specification, section 2.14.1 ("Lighting"), as restated in
tests/bridge/README.md. At the first surface a camera ray hits, with v = normalize(eye - p):

  colour = e + a_global k_a
         + sum_i att_i spot_i (k_a I_a,i + V_i (k_d I_d,i max(n.l_i, 0) + f_i k_s I_s,i S_i))
  alpha  = the material's diffuse alpha;  a miss gives the background colour and alpha.

k_a, e and the alpha come from the hit's gl_material attributes, the diffuse and specular terms
from its eval (components 0 and 1, so each is weighted by its own light colour), att_i spot_i
from gl_light.incident. V_i is 1 unless `shadows` is on, then 0 when a shadow ray toward light i
is blocked; the light's ambient term is kept in shadow. Every light is evaluated at every sample
(Mitsuba's `direct` picks one light per sample, which adds noise for several lights).

Parameters:

  eye             point   the camera position (v is computed from it, as in the README)
  global_ambient  vector  a_global (GL_LIGHT_MODEL_AMBIENT)                (0.2, 0.2, 0.2)
  background      vector  colour of a miss                                  (0, 0, 0)
  background_alpha float  alpha of a miss                                   0
  shadows         bool    trace a shadow ray per light                      false
  back_faces      string  "one_sided" | "two_sided": hit every face (sidedness is the
                          material's); "cull": ignore faces whose winding faces away from
                          the viewer, continuing the ray behind them       "one_sided"

The alpha is returned as the AOV `glA`; the film's own A channel is the coverage (Mitsuba sets it
from the returned `valid`, here "the ray hit something").
"""

import drjit as dr
import mitsuba as mi

from .gl_light import GLLight


def _vec(props, name, default):
    return [float(x) for x in (props.get(name) if name in props else default)]


class GLDirect(mi.SamplingIntegrator):
    def __init__(self, props):
        mi.SamplingIntegrator.__init__(self, props)
        self.eye = _vec(props, 'eye', (0.0, 0.0, 0.0))
        self.global_ambient = _vec(props, 'global_ambient', (0.2, 0.2, 0.2))
        self.background = _vec(props, 'background', (0.0, 0.0, 0.0))
        self.background_alpha = float(props.get('background_alpha', 0.0))
        self.shadows = bool(props.get('shadows', False))
        self.back_faces = str(props.get('back_faces', 'one_sided'))
        if self.back_faces not in ('one_sided', 'two_sided', 'cull'):
            raise ValueError(f'gl_direct: back_faces = {self.back_faces!r}')

    def _first_hit(self, scene, ray, active):
        """(ray, si) of the visible surface; ray is the one that hit it."""
        si = scene.ray_intersect(ray, active)
        if self.back_faces != 'cull':
            return ray, si
        # GL culls back faces before the depth test, so the visible surface is the first front
        # face along the ray: step through the back faces until a front face or nothing is hit.
        ray = mi.Ray3f(ray)

        def is_back(ray, si):
            return si.is_valid() & (dr.dot(si.n, ray.d) > 0)

        def step(ray, si):
            ray = si.spawn_ray(ray.d)
            return ray, scene.ray_intersect(ray, is_back(ray, si))

        return dr.while_loop((ray, si), is_back, step)

    def sample(self, scene, sampler, ray, medium=None, active=True):
        ray, si = self._first_hit(scene, ray, active)
        hit = active & si.is_valid()
        bsdf = si.bsdf(ray)
        # The hit point as a ray caster computes it, o + t d. Mitsuba's own si.p interpolates
        # barycentrics, which for the large rectangle standing in for an unbounded plane are
        # quantised to (half-size) * 2^-24 (6 cm at 1e6): t, computed in its local frame, is not.
        si.p = dr.select(hit, ray(si.t), si.p)
        # Only the normal of the shading frame matters to GL's isotropic terms. Rebuild the
        # tangents from it: `rectangle` keeps its scaled, non-orthonormal dp/du, dp/dv there and
        # `ellipsoids` leaves them zero, either of which would distort si.to_local.
        si.sh_frame = mi.Frame3f(si.sh_frame.n)
        v = dr.normalize(mi.Point3f(self.eye) - si.p)
        si.wi = si.to_local(v)

        k_a = bsdf.eval_attribute_3('ambient', si, hit)
        colour = bsdf.eval_attribute_3('emission', si, hit) + mi.Color3f(self.global_ambient) * k_a
        ctx_all, ctx_diffuse, ctx_specular = mi.BSDFContext(), mi.BSDFContext(), mi.BSDFContext()
        ctx_diffuse.component, ctx_specular.component = 0, 1

        for light in scene.emitters():
            if not isinstance(light, GLLight):
                raise TypeError(f'gl_direct: only gl_light emitters are supported, not {light}')
            l, dist, att_spot = light.incident(si.p)
            lit = hit & (att_spot > 0)
            colour += att_spot * k_a * light.ambient
            wo = si.to_local(l)
            if light.diffuse_rgb == light.specular_rgb:
                # One BSDF call: k_d I max(n.l,0) + f k_s I S = I (k_d max(n.l,0) + f k_s S).
                direct = bsdf.eval(ctx_all, si, wo, lit) * light.diffuse
            else:
                direct = (bsdf.eval(ctx_diffuse, si, wo, lit) * light.diffuse
                          + bsdf.eval(ctx_specular, si, wo, lit) * light.specular)
            if self.shadows:
                shadow_ray = si.spawn_ray_to(mi.Point3f(light.position)) if light.is_local else si.spawn_ray(l)
                lit &= ~scene.ray_test(shadow_ray, lit)
            colour += dr.select(lit, att_spot * direct, 0.0)

        colour = dr.select(hit, colour, mi.Color3f(self.background))
        alpha = dr.select(hit, bsdf.eval_attribute_1('alpha', si, hit), self.background_alpha)
        return colour, hit, [alpha]

    def aov_names(self):
        return ['glA']

    def to_string(self):
        return f'GLDirect[shadows={self.shadows}, back_faces={self.back_faces}]'


def register():
    mi.register_integrator('gl_direct', lambda props: GLDirect(props))
