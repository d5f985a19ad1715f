"""FTV (paper §5, Method 2): fidelity for texture values.

The image is split into the non-target part — paths with no vertex on a remapping object — and,
per remapping object, the target paths classified to it (§5.1, Fig. 7). Each target path keeps
exactly one remapping vertex x (and one more, weighted by its Alpha, at each transparent
remapping surface it passes: kernels/ftv.CASE_THROUGH_PHOTON); the pixel receives attenuation ×
w · t(u(y(L(x)))) (Eq. 1, 2, 5) with L(x) a converged radiance estimate, so a remapping object
shows only its ramp's colours.

Phase 1 — ray tracing (§5.2 step 1, §5.3). ftv_rays_per_pixel eye paths per pixel (Sobol
sampler, the same dimensions and estimator as the path tracer). A path scatters on non-target
objects exactly as PT does (NEE + BSDF sampling with MIS, Russian roulette, Cycles' bounce
limits) and its non-target contribution is PT's estimate restricted to paths that contain no
remapping vertex: it ends where it meets a remapping object (NEE toward an emissive triangle of
a remapping object is discarded, that light belongs to the object's own radiance). At the first
remapping object x the path picks one lobe group by the sampler's lobe number:
  case 1  with probability p_d (the closure's diffuse-lobe probability): x is stored as a
          photon-mapping vertex, attenuation β / p_d, radiance Le + L_diffuse(x).
  case 3  otherwise (glossy / glass lobes, renormalised): the specular lobes are sampled, the ray
          continues with β / (1 − p_d) · f cos / pdf, and at the next hit x':
     3a   x' on a remapping object: x' is classified the same way (case 1 stores x' — a mirror
          shows the ramp colours of the remapping object it reflects; case 3 continues = 3b);
     3c   x' on a non-target object (or a light, or the world): the LAST specular remapping vertex
          of the chain is stored as a path-tracing vertex (§5.6).
  A pure diffuse object always takes case 1, a pure mirror always case 3: the paper's cases.
  In 3b/3c the paper's text stores the first specular vertex; we store the last one, following
  §5.1 ("store the points on the object in the reflection"): a mirror reflecting a mirror that
  reflects a wall shows the second mirror's ramp (mapped from the wall), as seen in the first.
  A path whose ray is past a bounce limit when it reaches a remapping object keeps only that
  object's emission (an emission-only vertex), as PT does; a chain past the glossy limit stops.

Phase 2 — radiance at the remapping vertices.
  Photon-mapping vertices: progressive photon mapping (native/ppm.py, Hachisuka 2008) with
  photons from every emitter ∝ power (native/photons.py), deposited on the diffuse surfaces of
  the remapping objects. Radiance = Le + ρ_d/π · E, ρ_d the vertex's diffuse weight (including
  the Principled layer's 1 − F(ωo)). E's direct part: with ftv_direct_samples = M = 0 (the
  default) from photons too, as the paper; with M > 0 by next-event estimation, M light samples
  per vertex with shadow rays, and the photons skip their first hit (they carry the indirect
  light only). NEE lowers the RMSE but leaves per-vertex noise that dithers the ramp's steps,
  where the photon estimate, shared by neighbouring vertices, keeps them sharp (direct_phase;
  measured by bench/bench_ftv_radius.py --direct-samples and bench/evaluate.py, README).
  Initial radius: ftv_radius in scene units, or ftv_radius_relative × the bounding-box diagonal
  of the vertex's object. Radius schedule (ftv_radius_schedule): PROGRESSIVE, the paper's PPM
  update; PROBABILISTIC, Knaus & Zwicker 2011 (pass i gathers within r_i, a function of i and α
  alone, and the image averages the passes' estimates: independent passes; native/ppm.py).
  Emission (ftv_photon_emission): UNIFORM, the paper's (∝ power, then each light's own
  sampling); GUIDED (PROGRESSIVE only), a defensive mixture of that and a distribution learned
  from the earlier passes' deposits near the vertices, each photon's power divided by its
  density (native/photon_guide.py): the same estimate in expectation, more photons where they
  count.
  Path-tracing vertices (3c, glossy or mirror remapping surfaces, where photon density
  estimation cannot work): M sub-paths of BSDF-sampled path tracing with NEE/MIS through the
  specular lobes, M = ftv_glossy_samples (default 8). A sub-path whose first hit is a remapping
  object belongs to case 3a, not to this vertex, so the vertex's radiance is the conditional
  mean R = (Σ_j c_j + M · Le) / Σ_j [sub-path j leaves toward a non-target], with c_j the
  sub-path's one-sample estimate (0 beyond a remapping first hit); sub-path 0 re-uses the eye
  path's own direction (so the denominator is ≥ 1). Then E[contribution] = P(3c) · R = the
  specular radiance from non-target directions: the sum over all cases is PT's estimate. For a
  mirror R is exact per sub-path; for rough glossy R is a ratio estimator (bias O(1/M)).
  Le is carried by case 1 when p_d > 0, else by the 3c vertex.

Phase 3 — accumulation (Eq. 1, 2, 5): per pixel, the non-target sum plus, per remapping object,
Σ attenuation · w · t(u) over its vertices, divided by the pixel's ray count. Passes
"NonTarget" and "Remap <object name>". `Result.state` (an FTVState) keeps every vertex's pixel,
object, attenuation and converged radiance, so `reapply(state, objects)` re-textures with new
ramps / y_min / y_max / w_min without tracing.

Consistency: in a grey scene with a white ramp (t ≡ 1) and w_min = 0, w · t(u) = y = L, so FTV
converges to PT (up to PPM's vanishing bias). Photon paths have their own bounce limit
(max_bounces scatterings), so scenes where PT's bounce limits cut a visible share of light differ.
Documented limits: remapping vertices are assumed in air (IOR 1); spot/soft-falloff photon
emission and the Principled layer's non-reciprocity are approximated as photons.py describes.

Package (one file per phase): vertices.py (phase 1, §5.3: eye paths on path.drive with the
classification as its hook, the vertex tables), glossy.py (§5.6 sub-paths), direct.py (optional
NEE at photon-mapping vertices), render.py (the phases in order, the photon phase), steps.py
(the phases' common step/stop protocol), state.py (FTVState, accumulation, re-apply). The path tracing is kernels/path.py's and kernels/ftv.py's.
"""
from __future__ import annotations

from .photon_phase import independent_photon_passes  # noqa: F401
from .render import _FTV, render_ftv  # noqa: F401
from .state import (EMISSION_VERTEX, GLOSSY_VERTEX, PHOTON_VERTEX, FTVState, accumulate,  # noqa: F401
                    reapply)
