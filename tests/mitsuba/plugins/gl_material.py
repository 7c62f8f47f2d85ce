"""`gl_material`: an OpenGL fixed-function material (glMaterial) as a Mitsuba BSDF.

Source: OpenGL 2.1 specification, section 2.14.1 ("Lighting"), the diffuse and specular terms;
tests/bridge/README.md restates them and fixes the specular models:

  eval(wo = l) = k_d max(n.l, 0)  +  f k_s S          f = 1 if n.l > 0, else 0
      blinn:  S = max(n.h, 0)^shininess,  h = normalize(l + v)
      phong:  S = max(r.v, 0)^shininess,  r = 2 (n.l) n - l
      with x^0 = 1 (also 0^0).

n is the shading normal, (0, 0, 1) in Mitsuba's local shading frame: the interpolated vertex
normal of a mesh, the face normal with `face_normals`, the analytic normal of a sphere/disk.
v = normalize(eye - p), GL's local viewer, for either projection; si.wi keeps Mitsuba's meaning
(back along the ray), which differs from v for an orthographic camera.

Radiometric convention. Mitsuba's eval returns f_r * cos(theta_o): its `diffuse` BSDF gives
(k_d / pi) max(n.l, 0), so under a point light of intensity pi I it yields GL's k_d I cos / d^2.
This BSDF instead omits the 1/pi, so that it pairs with gl_light, whose weight is GL's I with no
pi: (this eval) * (gl_light weight) = k_d I_d max(n.l, 0) + f k_s I S, exactly GL's terms.
The two lobes are separate components so that an integrator can weight them with a light's
different diffuse and specular colours: BSDFContext.component = 0 evaluates only the diffuse
term, 1 only the specular term, the default (all) their sum.

Sidedness. Mitsuba's built-in BSDFs are one-sided (black when wi or wo is below the surface).
GL's are not, and neither is this one: with two-sided lighting off (two_sided = false, GL's
default) a back face is lit with the front material and the unflipped normal. With two_sided =
true (GL_LIGHT_MODEL_TWO_SIDE) a back face uses the back material and the negated normal.
"Back face" is decided as refshade does, by the winding (Mitsuba's geometric normal si.n, not
the shading normal) and the ray: back = dot(si.n, si.wi) < 0.

Parameters (colours are linear RGB vectors):

  eye          point    the camera position, for v                              (0, 0, 0)
  ambient, diffuse, specular, emission   k_a, k_d, k_s, e of the front material
  alpha        float    the diffuse alpha: the surface's opacity                1
  shininess    float    the specular exponent                                   0
  specular_model string "blinn" | "phong"                                       "blinn"
  two_sided    bool     GL_LIGHT_MODEL_TWO_SIDE                                 false
  back_ambient, back_diffuse, back_specular, back_emission, back_alpha, back_shininess
               the back material (two_sided only; default: the front one)

Attributes, for the integrator's terms that do not depend on a light direction
(eval_attribute_3 / eval_attribute_1): "ambient" (k_a), "emission" (e), "alpha" (k_d's alpha),
each of the material that applies to the face that was hit, and "front_alpha", the front
material's alpha whatever the side (what refshade's shadow rays use for translucent occluders).
"""

import drjit as dr
import mitsuba as mi

ALL_COMPONENTS = 0xFFFFFFFF  # BSDFContext.component when no single component is selected


def _vec(props, name, default):
    return [float(x) for x in (props.get(name) if name in props else default)]


def _gl_power(x, e):
    """x^e for x >= 0 with GL's convention x^0 = 1 (dr.power(0, 0) would give NaN via log2)."""
    if e == 0.0:
        return dr.full(mi.Float, 1.0, dr.width(x))
    return dr.power(x, e)


class GLMaterial(mi.BSDF):
    def __init__(self, props):
        mi.BSDF.__init__(self, props)
        front = {
            'ambient': _vec(props, 'ambient', (0.2, 0.2, 0.2)),
            'diffuse': _vec(props, 'diffuse', (0.8, 0.8, 0.8)),
            'specular': _vec(props, 'specular', (0.0, 0.0, 0.0)),
            'emission': _vec(props, 'emission', (0.0, 0.0, 0.0)),
            'alpha': float(props.get('alpha', 1.0)),
            'shininess': float(props.get('shininess', 0.0)),
        }
        back = {
            key: (_vec(props, 'back_' + key, value) if isinstance(value, list)
                  else float(props.get('back_' + key, value)))
            for key, value in front.items()
        }
        self.front, self.back = front, back
        self.eye = [float(x) for x in (props.get('eye') if 'eye' in props else (0.0, 0.0, 0.0))]
        self.two_sided = bool(props.get('two_sided', False))
        self.specular_model = str(props.get('specular_model', 'blinn'))
        if self.specular_model not in ('blinn', 'phong'):
            raise ValueError(f'gl_material: specular_model = {self.specular_model!r}: must be "blinn" or "phong"')
        sides = mi.BSDFFlags.FrontSide | mi.BSDFFlags.BackSide
        self.m_components = [mi.BSDFFlags.DiffuseReflection | sides,
                             mi.BSDFFlags.GlossyReflection | sides]
        self.m_flags = self.m_components[0] | self.m_components[1]

    def _is_back(self, si):
        """The facing test: the ray arrives on the side opposite the winding's normal."""
        if not self.two_sided:
            return mi.Bool(False)
        return dr.dot(si.n, si.to_world(si.wi)) < 0

    def _param(self, key, back):
        f, b = self.front[key], self.back[key]
        if isinstance(f, list):
            return dr.select(back, mi.Color3f(b), mi.Color3f(f)) if f != b else mi.Color3f(f)
        return dr.select(back, b, f) if f != b else mi.Float(f)

    def eval(self, ctx, si, wo, active=True):
        back = self._is_back(si)
        v = si.to_local(dr.normalize(mi.Point3f(self.eye) - si.p))
        # A back face with two-sided lighting uses the negated normal: mirroring v and l through
        # the tangent plane negates their z (n.v, n.l) and keeps l.v, which is the same thing.
        v = mi.Vector3f(v.x, v.y, dr.select(back, -v.z, v.z))
        l = mi.Vector3f(wo.x, wo.y, dr.select(back, -wo.z, wo.z))
        n_dot_l = l.z
        value = mi.Color3f(0.0)
        if ctx.component in (0, ALL_COMPONENTS):
            value += self._param('diffuse', back) * dr.maximum(n_dot_l, 0.0)
        if ctx.component in (1, ALL_COMPONENTS):
            if self.specular_model == 'blinn':
                h = dr.normalize(l + v)
                base = dr.maximum(h.z, 0.0)
            else:
                r_dot_v = 2.0 * n_dot_l * v.z - dr.dot(l, v)   # r = 2 (n.l) n - l
                base = dr.maximum(r_dot_v, 0.0)
            if self.front['shininess'] == self.back['shininess']:
                s = _gl_power(base, self.front['shininess'])
            else:
                s = dr.select(back, _gl_power(base, self.back['shininess']),
                              _gl_power(base, self.front['shininess']))
            value += dr.select(n_dot_l > 0, self._param('specular', back) * s, 0.0)
        return dr.select(active, value, 0.0)

    def pdf(self, ctx, si, wo, active=True):
        # Only for Mitsuba's own integrators: sample() draws cosine-weighted directions.
        return dr.select(active & (wo.z > 0), mi.warp.square_to_cosine_hemisphere_pdf(wo), 0.0)

    def eval_pdf(self, ctx, si, wo, active=True):
        return self.eval(ctx, si, wo, active), self.pdf(ctx, si, wo, active)

    def sample(self, ctx, si, sample1, sample2, active=True):
        bs = dr.zeros(mi.BSDFSample3f)
        bs.wo = mi.warp.square_to_cosine_hemisphere(sample2)
        bs.pdf = mi.warp.square_to_cosine_hemisphere_pdf(bs.wo)
        bs.eta = 1.0
        bs.sampled_type = mi.UInt32(+mi.BSDFFlags.DiffuseReflection)
        bs.sampled_component = mi.UInt32(0)
        value = self.eval(ctx, si, bs.wo, active)
        return bs, dr.select(active & (bs.pdf > 0), value / bs.pdf, 0.0)

    def has_attribute(self, name, active=True):
        return name in ('ambient', 'emission', 'alpha', 'front_alpha')

    def eval_attribute_3(self, name, si, active=True):
        if name not in ('ambient', 'emission'):
            raise ValueError(f'gl_material: no colour attribute {name!r}')
        return self._param(name, self._is_back(si))

    def eval_attribute_1(self, name, si, active=True):
        if name == 'front_alpha':                 # what a shadow ray crossing the surface sees
            return mi.Float(self.front['alpha'])
        if name != 'alpha':
            raise ValueError(f'gl_material: no float attribute {name!r}')
        return self._param('alpha', self._is_back(si))

    def to_string(self):
        return f'GLMaterial[{self.specular_model}, two_sided={self.two_sided}]'


def register():
    mi.register_bsdf('gl_material', lambda props: GLMaterial(props))
