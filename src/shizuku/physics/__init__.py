"""One module per physical term of the paper's eq. (2) and the density-uniformisation step.

Each module holds small pair functions (the physics of one interaction, reusable by another
backend) and the numba particle loops that sum them.
"""
