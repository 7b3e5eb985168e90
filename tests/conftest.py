"""Import the package first: ``import embodyrl`` picks the headless OpenGL backend, which
MuJoCo reads once, when it is first imported."""

import embodyrl  # noqa: F401
