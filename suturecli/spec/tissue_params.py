"""Task-file section `tissue.model`: the lumped needle-tissue model's parameters and their sources.

The model (`suturecli.sim.tissue`) follows Jackson and Cavusoglu, "Modeling of needle-tissue interaction
forces during surgical suturing", ICRA 2012 (doi 10.1109/ICRA.2012.6224756): friction along the part of
the needle inside the tissue, tissue compression from the area the needle sweeps off its own track, and
a cutting force at the tip. Their fitted phantom coefficients were not available to this project, so the
defaults below are built from other published measurements of skin and soft tissue; each default says
where its number comes from and which are derived or assumed. With them the default task's needle feels
about 1.2 N at most (cutting + friction), inside the 0.1..5 N a few published suturing forces span.
"""

from __future__ import annotations

from typing import Literal

from pydantic import BaseModel, ConfigDict, Field

from .validation import Real


class _Section(BaseModel):
    model_config = ConfigDict(extra="forbid")


class TissueModel(_Section):
    """Lumped needle-tissue model of a slab below the tissue surface (`kind: none` turns it off)."""

    kind: Literal["none", "lumped"] = Field(
        default="lumped", description="`lumped`: friction + compression + cutting; `none`: no tissue forces"
    )
    # Assumed: a skin-and-subcutis pad or suture phantom block; deeper than every bundled bite (< 4 mm),
    # so the needle leaves through the surface, not the underside.
    thickness_m: Real = Field(
        default=0.01, gt=0.0, le=0.2, description="slab thickness below the surface plane [m]"
    )
    # Cutting: Maloney et al., "Comparative analysis of taper point and reverse cutting needles on skin
    # puncture force", Dermatol. Surg.: mean puncture force of human abdominal skin 0.48-1.00 N, rising
    # with needle body diameter (RB-1 3-0 taper 1.00 N, PS-2 3-0 reverse cutting 0.95 N). The default
    # 1 inch needle is at least that large, so the top of the range. Cross-check (derived): fracture
    # toughness of porcine skin from needle insertion, ~1.1 kJ/m^2 (table in Recent Advances in Soft
    # Biological Tissue Manipulating Technologies, Chin. J. Mech. Eng. 2022, doi 10.1186/s10033-022-00767-4),
    # times a ~0.9 mm cut width gives ~1 N (the work-of-fracture balance of Azar & Hayward 2008).
    cutting_force_n: Real = Field(
        default=1.0, ge=0.0, le=100.0,
        description="cutting force at the tip while it advances into uncut tissue [N]",
    )
    # Assumed: the tissue ahead of the tip deforms before the crack runs (the deformation phase before
    # puncture in Frick et al., J. Biomech. 34(10):1335-1340, 2001, and Khadem et al., RA-L 2016,
    # doi 10.1109/LRA.2016.2528301); 0.5 mm keeps the cutting force a smooth ramp at a 1 kHz step.
    cutting_ramp_m: Real = Field(
        default=5.0e-4, gt=0.0, le=0.01,
        description="tip travel over which the cutting force builds up or relaxes [m]",
    )
    # Derived: Barnett, Lee and Moore (J. Manuf. Sci. Eng. 2015, doi 10.1115/1.4030374) split the
    # insertion force into tearing 61 %, spreading 18 % and friction 21 %. Friction / cutting = 21/79
    # of the 1 N cutting force, reached with the default needle's whole bite (~20 mm of needle) inside:
    # 0.27 N / 0.02 m = 13 N/m.
    friction_n_per_m: Real = Field(
        default=13.0, ge=0.0, le=1.0e4,
        description="static (Coulomb) friction per unit length of needle inside the tissue [N/m]",
    )
    # Assumed: needle-tissue friction builds up over a short slip while the surrounding tissue deforms
    # (Kim and Lee 2016, "An empirical model of friction force between a needle and soft tissue", who fit
    # a Dahl model to porcine tissue); 0.2 mm is an assumed value, well below the ~20 mm slid per throw.
    friction_presliding_m: Real = Field(
        default=2.0e-4, gt=0.0, le=0.01,
        description="slip over which friction builds up to its Coulomb value (Dahl model) [m]",
    )
    # Assumed: the tissue pushes the needle back toward its track with force per unit needle length
    # k_c * offset, so the total is k_c times the area between needle and track (Jackson & Cavusoglu's
    # swept-area compression). For a slender rod in an elastic medium k_c is of the order of the medium's
    # Young's modulus (Winkler foundation); 50 kPa is an assumed soft skin-phantom modulus.
    compression_n_per_m2: Real = Field(
        default=5.0e4, ge=0.0, le=1.0e8,
        description="compression force per unit area between needle and its track [N/m^2]",
    )
