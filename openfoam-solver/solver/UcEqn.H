// Gas momentum, model A: the gas carries alphac*grad(p); laminar stress
fvVectorMatrix UcEqn
(
    fvm::ddt(alphac, Uc) + fvm::div(alphaPhic, Uc)
  - fvm::Sp(fvc::ddt(alphac) + fvc::div(alphaPhic), Uc)
  - fvm::laplacian(alphac*nuc, Uc)
  - fvc::div(alphac*nuc*dev2(T(fvc::grad(Uc))))
 ==
    cloudSU
);

UcEqn.relax();

volScalarField rAUc(1.0/UcEqn.A());
surfaceScalarField rAUcf("Dp", fvc::interpolate(rAUc));

// Explicit forces as fluxes: particle source Ksl*Up/rho and alphac*g
surfaceScalarField phicForces
(
    fvc::flux(rAUc*cloudVolSUSu) + alphacf*rAUcf*(g & mesh.Sf())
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
