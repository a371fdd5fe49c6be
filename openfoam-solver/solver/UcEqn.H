// Gas momentum, model A: the gas carries alphac*grad(p); laminar stress
fvVectorMatrix UcEqn
(
    fvm::ddt(alphac, Uc) + fvm::div(alphaPhic, Uc)
  - fvm::Sp(fvc::ddt(alphac) + fvc::div(alphaPhic), Uc)
  - fvm::laplacian(alphac*nuc, Uc)
  - fvc::div(alphac*nuc*dev2(T(fvc::grad(Uc))))
 ==
  - fvm::Sp(KslByRho, Uc)
);

UcEqn.relax();

volScalarField rAUc(1.0/UcEqn.A());

// Face coefficient from the interpolated diagonal, not the interpolated
// inverse (DPMFoam's choice): next to a jump of Ksl (distributor, bed
// surface, bubbles) interpolate(1/A) is dominated by the drag-free side and
// the face balance carries almost none of the bed cell's drag.
surfaceScalarField rAUcf("Dp", 1.0/fvc::interpolate(UcEqn.A()));

// Explicit forces as fluxes.  The drag enters each face balance as the mean
// of its two cells' drag on the gas, with the implicit part Ksl_f (u_f - u_f^old)
// that vanishes once the flux settles (deferred correction at the faces).
// So the face balances, summed across the bed, give exactly the drag the
// parcels feel: the bed's pressure drop carries its weight.  (Written with
// the cell's Ksl Uc instead, the explicit part mixes the cell average Uc
// into the face balance and the pressure drop misses up to 6 % of the drag
// in a bubbling bed.)
surfaceScalarField phicForces
(
    rAUcf
   *(
        fvc::flux(dragByRho)
      + fvc::interpolate(KslByRho)*phic
      + alphacf*(g & mesh.Sf())
    )
);

if (pimple.momentumPredictor())
{
    solve
    (
        UcEqn
     ==
        fvc::reconstruct
        (
            phicForces/rAUcf - alphacf*fvc::snGrad(p)*mesh.magSf()
        )
    );
}
