# The render kernels: each method's own (renderer.cpp's kernel table) and render.comp (any method, AOVs).
set(render_kernels
  render.comp
  render_srbf.comp
  render_cosine.comp
  render_env.comp
  render_brdf.comp
  render_mis.comp
  render_ris.comp
  render_srbf_ris.comp
  render_brdf_srbf.comp
)
srbf_add_shaders(srbf_kernels
  test_sg.comp
  test_texel.comp
  test_rgl.comp
  render_background.comp
  ${render_kernels}
  preview_display.comp
)
# The ray-tracing kernels of the tests and `bench rays`, one per kind of ray (trace_rays.comp).
srbf_add_shader_variants(srbf_kernels _closest SRBF_ANY_HIT=0 trace_rays.comp trace_rays_wide.comp)
srbf_add_shader_variants(srbf_kernels _any SRBF_ANY_HIT=1 trace_rays.comp trace_rays_wide.comp)
# The render kernels without the RGL materials' code (material.glsl's SRBF_RGL), which the
# renderer runs on scenes that have none.
srbf_add_shader_variants(srbf_kernels _norgl SRBF_RGL=0
  ${render_kernels}
)
# And without the measured tables' code either (SRBF_LAMBERT_ONLY), for scenes of Lambert
# materials alone.
srbf_add_shader_variants(srbf_kernels _lambert SRBF_LAMBERT_ONLY=1
  ${render_kernels}
)
