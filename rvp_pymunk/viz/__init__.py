"""Pictures of the method: matplotlib plots and the paper's figures (``plots``), headless
pygame frame dumps and animations (``frames``). Each imports its drawing library inside, so
``import rvp_pymunk`` and planning load neither matplotlib nor pygame."""
