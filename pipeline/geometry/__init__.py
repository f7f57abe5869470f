"""Pure numpy kernels. Nothing here imports pxr, pymeshlab, xatlas or OpenImageIO."""
