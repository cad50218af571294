"""Results out of lisfem: JSON, VTK (meshio), values with errors, and figures in one style
(scene and sweep plots)."""
