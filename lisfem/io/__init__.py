"""Results out of lisfem: JSON, VTK (meshio) and plots; numbers printed to their digits."""
