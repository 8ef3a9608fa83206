srbf_add_shaders(srbf_kernels
  test_sg.comp
  test_texel.comp
  test_rgl.comp
  trace_rays.comp
  trace_rays_wide.comp
  render.comp
  render_srbf.comp
  render_cosine.comp
  render_env.comp
  render_brdf.comp
  render_mis.comp
  render_ris.comp
  render_brdf_srbf.comp
  preview_display.comp
)
# The render kernels without the RGL materials' code (material.glsl's SRBF_RGL), which the
# renderer runs on scenes that have none.
srbf_add_shader_variants(srbf_kernels _norgl SRBF_RGL=0
  render.comp
  render_srbf.comp
  render_cosine.comp
  render_env.comp
  render_brdf.comp
  render_mis.comp
  render_ris.comp
  render_brdf_srbf.comp
)
