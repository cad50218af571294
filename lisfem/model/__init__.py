"""What a problem is: the scene, its terms and parameters, the elements and the problem
kinds (the hooks a layer on top fills)."""
