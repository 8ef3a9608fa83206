srbf_add_shaders(srbf_kernels
  test_sg.comp
  test_texel.comp
  trace_rays.comp
  render.comp
  render_srbf.comp
  preview_display.comp
)
