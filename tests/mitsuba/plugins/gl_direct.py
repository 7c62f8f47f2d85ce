"""`gl_direct`: OpenGL's local illumination at the surfaces a camera ray sees, every light summed.

Source: OpenGL 2.1 specification, section 2.14.1 ("Lighting"), as restated in
tests/bridge/README.md; compositing and shadows as refshade's src/render/integrator.rs defines them.
At a surface point p, with v = normalize(eye - p) (gl_material's parameter eye):

  c = e + a_global k_a
    + sum_i att_i spot_i (k_a I_a,i + V_i (k_d I_d,i max(n.l_i, 0) + f_i k_s I_s,i S_i))

k_a, e and the alpha a (the diffuse alpha, clamped to [0, 1]) come from the hit's gl_material
attributes, the diffuse and specular terms from its eval (components 0 and 1, so each is
weighted by its own light colour), att_i spot_i from gl_light.incident. Every light is evaluated
at every sample (Mitsuba's `direct` picks one light per sample, which adds noise).

V_i = 1 unless `shadows` is on; then it is the transmittance toward light i: 0 behind an opaque
occluder, and through translucent ones the product of (1 - alpha) of each occluder's front
material. The light's ambient term is kept in shadow.

Compositing, front to back with transmittance T = 1 at the eye: each surface adds T a c and
leaves T (1 - a); the ray goes on while T > 0, for at most `max_depth` surfaces. Then the
background adds T b_a b_rgb, and the alpha is 1 - T + T b_a. So the colour is premultiplied;
with opaque materials it is the hit's c (alpha 1) or b_a b_rgb (alpha b_a) on a miss.

Parameters:

  global_ambient  vector  a_global (GL_LIGHT_MODEL_AMBIENT)                (0.2, 0.2, 0.2)
  background      vector  b_rgb                                             (0, 0, 0)
  background_alpha float  b_a                                               0
  shadows         bool    trace shadow rays                                 false
  back_faces      string  "one_sided" | "two_sided": every face is shaded (the material
                          handles the side); "cull": faces whose winding faces away from the
                          viewer are passed through                        "one_sided"
  translucent     bool    some material has alpha < 1: composite through surfaces and let
                          shadow rays through translucent occluders; false: stop at the first
                          surface (the same result for opaque scenes, in straight-line code)
                                                                            false
  max_depth       int     most surfaces composited along a camera ray       64
  moments         bool    also return the squares of the sample's colour and alpha as the
                          AOVs sq.R, sq.G, sq.B, sq.A: with the box filter the film averages
                          them into the pixel's second moments (for variance estimates)
                                                                            false

The alpha is returned as the AOV `glA`; the film's own A channel is Mitsuba's coverage (it sets
it from the returned `valid`, here "the ray hit something").
"""

import drjit as dr
import mitsuba as mi

from .gl_light import GLLight


def _vec(props, name, default):
    return [float(x) for x in (props.get(name) if name in props else default)]


def _past(ray, si):
    """The ray continued just past the surface si on the same line, as refshade continues a
    camera ray through a translucent or culled surface. (Mitsuba's spawn_ray moves the origin
    along the normal instead, by (1 + max|p|) 8.9e-5: a sideways shift that would misplace
    everything seen through the surface.) The step along the ray is that offset divided by
    |cos| (at least 1e-2), so it leaves the surface by the same distance."""
    cos = dr.maximum(dr.abs(dr.dot(si.n, ray.d)), 1e-2)
    dt = mi.math.RayEpsilon * (1.0 + dr.max(dr.abs(si.p))) / cos
    return mi.Ray3f(ray(si.t + dt), ray.d)


class GLDirect(mi.SamplingIntegrator):
    def __init__(self, props):
        mi.SamplingIntegrator.__init__(self, props)
        self.global_ambient = _vec(props, 'global_ambient', (0.2, 0.2, 0.2))
        self.background = _vec(props, 'background', (0.0, 0.0, 0.0))
        self.background_alpha = float(props.get('background_alpha', 0.0))
        self.shadows = bool(props.get('shadows', False))
        self.back_faces = str(props.get('back_faces', 'one_sided'))
        if self.back_faces not in ('one_sided', 'two_sided', 'cull'):
            raise ValueError(f'gl_direct: back_faces = {self.back_faces!r}')
        self.translucent = bool(props.get('translucent', False))
        self.max_depth = int(props.get('max_depth', 64))
        self.moments = bool(props.get('moments', False))
        if self.max_depth < 1:
            raise ValueError('gl_direct: max_depth must be at least 1')

    def _next_surface(self, scene, ray, active):
        """(ray, si) of the next surface to shade along ray; the returned ray is the one that
        hit it (ray(si.t) = the hit point)."""
        # Camera rays and their continuations are coherent: Embree's coherent traversal makes
        # them about 3x faster on the 100k-triangle sphere (bench.py), with the same hits.
        si = scene.ray_intersect(ray, mi.RayFlags.All, True, active)
        if self.back_faces != 'cull':
            return ray, si
        # GL culls back faces before the depth test, so the visible surface is the first front
        # face along the ray: step through the back faces.
        ray = mi.Ray3f(ray)

        def is_back(ray, si):
            return si.is_valid() & (dr.dot(si.n, ray.d) > 0)

        def step(ray, si):
            ray = _past(ray, si)
            return ray, scene.ray_intersect(ray, mi.RayFlags.All, True, is_back(ray, si))

        return dr.while_loop((ray, si), is_back, step)

    def _visibility(self, scene, si, light, l, active):
        """V toward the light (direction l) from si: 0 or 1 in opaque scenes, else the
        transmittance. Mitsuba offsets the ray origin by (1 + max|p|) 8.9e-5 along the normal."""
        def toward_light(s, d):
            return s.spawn_ray_to(mi.Point3f(light.position)) if light.is_local else s.spawn_ray(d)

        ray = toward_light(si, l)
        if not self.translucent:
            return dr.select(scene.ray_test(ray, active), 0.0, 1.0)

        def go_on(ray, t, active):
            return active

        def cross(ray, t, active):
            s = scene.ray_intersect(ray, active)
            hit = active & s.is_valid()
            alpha = dr.clip(s.bsdf().eval_attribute_1('front_alpha', s, hit), 0.0, 1.0)
            t = dr.select(hit, t * (1.0 - alpha), t)
            return toward_light(s, ray.d), t, hit & (t > 0)

        _, t, _ = dr.while_loop((mi.Ray3f(ray), mi.Float(1.0), mi.Bool(active)), go_on, cross)
        return t

    def _shade(self, scene, ray, si, active):
        """(c, a) at the surface si hit by ray: GL's colour and the clamped diffuse alpha."""
        hit = active & si.is_valid()
        bsdf = si.bsdf()
        # The hit point as a ray caster computes it, o + t d. Mitsuba's own si.p interpolates
        # barycentrics, which for the large rectangle standing in for an unbounded plane are
        # quantised to (half-size) * 2^-24 (6 cm at 1e6): t, computed in its local frame, is not.
        si.p = dr.select(hit, ray(si.t), si.p)

        k_a = bsdf.eval_attribute_3('ambient', si, hit)
        colour = bsdf.eval_attribute_3('emission', si, hit) + mi.Color3f(self.global_ambient) * k_a
        ctx_all, ctx_diffuse, ctx_specular = mi.BSDFContext(), mi.BSDFContext(), mi.BSDFContext()
        ctx_diffuse.component, ctx_specular.component = 0, 1

        for light in scene.emitters():
            if not isinstance(light, GLLight):
                raise TypeError(f'gl_direct: only gl_light emitters are supported, not {light}')
            l, _, att_spot = light.incident(si.p)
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
                direct *= self._visibility(scene, si, light, l, lit)
            colour += dr.select(lit, att_spot * direct, 0.0)

        alpha = dr.clip(bsdf.eval_attribute_1('alpha', si, hit), 0.0, 1.0)
        return dr.select(hit, colour, 0.0), dr.select(hit, alpha, 0.0)

    def sample(self, scene, sampler, ray, medium=None, active=True):
        if not self.translucent:
            ray, si = self._next_surface(scene, ray, active)
            hit = active & si.is_valid()
            colour, _ = self._shade(scene, ray, si, hit)
            transmittance = dr.select(hit, 0.0, 1.0)   # every material is opaque
        else:
            def go_on(ray, colour, transmittance, depth, hit_any, active):
                return active

            def composite(ray, colour, transmittance, depth, hit_any, active):
                ray, si = self._next_surface(scene, ray, active)
                hit = active & si.is_valid()
                c, a = self._shade(scene, ray, si, hit)
                colour = dr.select(hit, colour + transmittance * a * c, colour)
                transmittance = dr.select(hit, transmittance * (1.0 - a), transmittance)
                depth = dr.select(hit, depth + 1, depth)
                active = hit & (transmittance > 0) & (depth < self.max_depth)
                return _past(ray, si), colour, transmittance, depth, hit_any | hit, active

            state = (mi.Ray3f(ray), mi.Color3f(0.0), mi.Float(1.0), mi.UInt32(0), mi.Bool(False),
                     mi.Bool(active))
            _, colour, transmittance, _, hit, _ = dr.while_loop(state, go_on, composite)

        b_a = self.background_alpha
        colour = colour + transmittance * b_a * mi.Color3f(self.background)
        alpha = 1.0 - transmittance + transmittance * b_a
        if self.moments:
            return colour, hit, [alpha, colour.x * colour.x, colour.y * colour.y,
                                 colour.z * colour.z, alpha * alpha]
        return colour, hit, [alpha]

    def aov_names(self):
        return ['glA', 'sq.R', 'sq.G', 'sq.B', 'sq.A'] if self.moments else ['glA']

    def to_string(self):
        return (f'GLDirect[shadows={self.shadows}, back_faces={self.back_faces}, '
                f'translucent={self.translucent}]')


def register():
    mi.register_integrator('gl_direct', lambda props: GLDirect(props))
