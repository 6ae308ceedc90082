#!/usr/bin/env bash
# Peer benchmark: OpenFOAM's interFoam (v1912, Debian package `openfoam`) on the layout of
# `fluid-solver bench`'s tank, timed on this machine in the same run as our solver.
#
#   run.sh WORKDIR WARMUP STEPS OUT_JSON
#
# The case is written here from scratch (no OpenFOAM file is copied): 12 m x 1.5 m,
# h = 0.9 m, 1200 columns of dx = 0.01 m, a free-surface band 0.87-0.93 m of 36 cells
# (15 per wave height of case 1), 30 cells below and 20 above graded 10:1 towards the band
# (103 200 cells, ours has 102 600 around the ice hole, which this case does not cut out).
# Still water in the closed tank: OpenFOAM's own StokesI generating boundary (waves2Foam's
# relaxation zones are not in Debian) diverged on this graded mesh (velocities growing ~1.6x
# every 20 steps from the first step, FPE at t = 0.074 s, also with a wall at the far end
# and no active absorption; the closed tank is steady), so the peer is timed without
# waves. Our bench's 220 steps are the first 0.11 s of a 1.6 s ramp, also nearly at rest
# (interFoam's Courant number with the wave inlet stayed below 0.01 for the first 0.06 s).
# Same algorithm as our bench: Euler, fixed dt = 0.0005 s, momentum predictor, 3 pressure
# correctors, linearUpwind momentum, explicit MULES with 3 alpha sub-cycles, p_rgh by PCG
# (DIC) and the final corrector by GAMG. Timed on 1 rank and on 2 MPI ranks: ExecutionTime (CPU s of the master rank) and
# ClockTime (wall s) from the log, between the end of the warm-up and the last step.
#
# Writes OUT_JSON: {"solver", "cells", "steps", "us_per_cell_step_1rank",
# "us_per_cell_step_2ranks", "wall_us_per_cell_step_1rank", "wall_us_per_cell_step_2ranks",
# "pressure_iterations_mean"} (the last: p_rgh iterations of a step, all correctors, 1 rank).
set -euo pipefail
if [ $# -ne 4 ]; then
    echo "usage: run.sh WORKDIR WARMUP STEPS OUT_JSON" >&2
    exit 2
fi
work=$(realpath -m "$1") warmup=$2 steps=$3 out=$(realpath -m "$4")
if ! command -v interFoam >/dev/null 2>&1; then
    echo "run.sh: interFoam not found (install the Debian package openfoam)" >&2
    exit 3
fi
# the Debian build finds its etc/ files through WM_PROJECT_DIR (its bashrc needs tools
# that package does not ship)
export WM_PROJECT_DIR=${WM_PROJECT_DIR:-/usr/share/openfoam}
dt=0.0005
end=$(python3 -c "print(($warmup + $steps) * $dt)")

rm -rf "$work" && mkdir -p "$work/0" "$work/constant" "$work/system"
cd "$work"

header() { # class object
    printf 'FoamFile\n{\n    version 2.0;\n    format ascii;\n    class %s;\n    object %s;\n}\n' "$1" "$2"
}

{ header dictionary blockMeshDict; cat <<'EOF'
scale 1;
vertices
(
    (0 0 0) (12 0 0) (12 0.87 0) (0 0.87 0)
    (0 0 0.01) (12 0 0.01) (12 0.87 0.01) (0 0.87 0.01)
    (0 0.93 0) (12 0.93 0) (12 0.93 0.01) (0 0.93 0.01)
    (0 1.5 0) (12 1.5 0) (12 1.5 0.01) (0 1.5 0.01)
);
blocks
(
    hex (0 1 2 3 4 5 6 7) (1200 30 1) simpleGrading (1 0.1 1)
    hex (3 2 9 8 7 6 10 11) (1200 36 1) simpleGrading (1 1 1)
    hex (8 9 13 12 11 10 14 15) (1200 20 1) simpleGrading (1 10 1)
);
boundary
(
    left   { type wall; faces ((0 4 7 3) (3 7 11 8) (8 11 15 12)); }
    right  { type wall; faces ((1 2 6 5) (2 9 10 6) (9 13 14 10)); }
    ground { type wall;  faces ((0 1 5 4)); }
    top    { type patch; faces ((12 15 14 13)); }
    frontAndBack
    {
        type empty;
        faces ((0 3 2 1) (4 5 6 7) (3 8 9 2) (7 6 10 11) (8 12 13 9) (11 10 14 15));
    }
);
EOF
} > system/blockMeshDict

{ header dictionary controlDict; cat <<EOF
application interFoam;
startFrom startTime;
startTime 0;
stopAt endTime;
endTime $end;
deltaT $dt;
writeControl timeStep;
writeInterval 100000000;
writeFormat binary;
runTimeModifiable false;
adjustTimeStep no;
maxCo 1;
maxAlphaCo 1;
EOF
} > system/controlDict

{ header dictionary fvSchemes; cat <<'EOF'
ddtSchemes { default Euler; }
gradSchemes { default Gauss linear; }
divSchemes
{
    div(rhoPhi,U) Gauss linearUpwind grad(U);
    div(phi,alpha) Gauss vanLeer;
    div(phirb,alpha) Gauss linear;
    div(((rho*nuEff)*dev2(T(grad(U))))) Gauss linear;
}
laplacianSchemes { default Gauss linear corrected; }
interpolationSchemes { default linear; }
snGradSchemes { default corrected; }
EOF
} > system/fvSchemes

{ header dictionary fvSolution; cat <<'EOF'
solvers
{
    "alpha.water.*" { nAlphaCorr 1; nAlphaSubCycles 3; cAlpha 1; MULESCorr no; }
    "pcorr.*" { solver PCG; preconditioner DIC; tolerance 1e-7; relTol 0; }
    p_rgh { solver PCG; preconditioner DIC; tolerance 1e-7; relTol 0.05; }
    p_rghFinal { solver GAMG; smoother DIC; tolerance 1e-7; relTol 0; }
    "(U|UFinal)" { solver smoothSolver; smoother symGaussSeidel; tolerance 1e-9; relTol 0; }
}
PIMPLE
{
    momentumPredictor yes;
    nOuterCorrectors 1;
    nCorrectors 3;
    nNonOrthogonalCorrectors 0;
}
EOF
} > system/fvSolution

{ header dictionary setFieldsDict; cat <<'EOF'
defaultFieldValues (volScalarFieldValue alpha.water 0);
regions
(
    boxToCell { box (-1 -1 -1) (13 0.9 1); fieldValues (volScalarFieldValue alpha.water 1); }
);
EOF
} > system/setFieldsDict

{ header dictionary decomposeParDict; cat <<'EOF'
numberOfSubdomains 2;
method simple;
simpleCoeffs { n (2 1 1); delta 0.001; }
EOF
} > system/decomposeParDict

{ header uniformDimensionedVectorField g; cat <<'EOF'
dimensions [0 1 -2 0 0 0 0];
value (0 -9.81 0);
EOF
} > constant/g

{ header dictionary transportProperties; cat <<'EOF'
phases (water air);
water { transportModel Newtonian; nu 1e-06; rho 1000; }
air { transportModel Newtonian; nu 1.48e-05; rho 1; }
sigma 0;
EOF
} > constant/transportProperties

{ header dictionary turbulenceProperties; echo "simulationType laminar;"; } \
    > constant/turbulenceProperties

{ header volVectorField U; cat <<'EOF'
dimensions [0 1 -1 0 0 0 0];
internalField uniform (0 0 0);
boundaryField
{
    left { type noSlip; }
    right { type noSlip; }
    ground { type noSlip; }
    top { type pressureInletOutletVelocity; value uniform (0 0 0); }
    frontAndBack { type empty; }
}
EOF
} > 0/U

{ header volScalarField alpha.water; cat <<'EOF'
dimensions [0 0 0 0 0 0 0];
internalField uniform 0;
boundaryField
{
    left { type zeroGradient; }
    right { type zeroGradient; }
    ground { type zeroGradient; }
    top { type inletOutlet; inletValue uniform 0; value uniform 0; }
    frontAndBack { type empty; }
}
EOF
} > 0/alpha.water

{ header volScalarField p_rgh; cat <<'EOF'
dimensions [1 -1 -2 0 0 0 0];
internalField uniform 0;
boundaryField
{
    left { type fixedFluxPressure; value uniform 0; }
    right { type fixedFluxPressure; value uniform 0; }
    ground { type fixedFluxPressure; value uniform 0; }
    top { type totalPressure; p0 uniform 0; }
    frontAndBack { type empty; }
}
EOF
} > 0/p_rgh

blockMesh > log.blockMesh 2>&1
setFields > log.setFields 2>&1
cells=$(checkMesh -constant 2>/dev/null | awk '/^ *cells:/ {print $2; exit}')
cp -r 0 0.orig

# CPU and wall seconds between the end of step `warmup` and the last step of a log, and
# the p_rgh iterations of the timed steps
timing() {
    awk -v w="$warmup" '
        /^Time = / { n++ }
        /Solving for p_rgh/ && n > w { sub(/.*No Iterations /, ""); its += $1 }
        /^ExecutionTime/ { if (n == w) { e0 = $3; c0 = $7 } e1 = $3; c1 = $7 }
        END { if (e0 == "") exit 1; print e1 - e0, c1 - c0, its }' "$1"
}

echo "run.sh: interFoam, $cells cells, 1 rank, $warmup + $steps steps" >&2
interFoam > log.interFoam.1 2>&1
read -r cpu1 wall1 its1 < <(timing log.interFoam.1)

echo "run.sh: interFoam, 2 MPI ranks" >&2
decomposePar -force > log.decomposePar 2>&1
mpirun --allow-run-as-root --oversubscribe -np 2 interFoam -parallel > log.interFoam.2 2>&1
read -r cpu2 wall2 its2 < <(timing log.interFoam.2)

python3 - "$cells" "$steps" "$cpu1" "$wall1" "$cpu2" "$wall2" "$its1" "$out" <<'EOF'
import json, sys
cells, steps = int(sys.argv[1]), int(sys.argv[2])
cpu1, wall1, cpu2, wall2, its1 = map(float, sys.argv[3:8])
us = lambda s: s * 1e6 / (cells * steps)
json.dump({
    "solver": "interFoam v1912 (Debian openfoam)",
    "cells": cells,
    "steps": steps,
    "us_per_cell_step_1rank": us(cpu1),
    "us_per_cell_step_2ranks": us(cpu2),
    "wall_us_per_cell_step_1rank": us(wall1),
    "wall_us_per_cell_step_2ranks": us(wall2),
    "pressure_iterations_mean": its1 / steps,
}, open(sys.argv[8], "w"), indent=2)
EOF
echo "run.sh: wrote $out" >&2
