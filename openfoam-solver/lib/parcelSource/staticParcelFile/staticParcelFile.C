/*---------------------------------------------------------------------------*\
    bgk-cfdem: OpenFOAM side of the CFD-DEM coupling (OpenFOAM v1912)
\*---------------------------------------------------------------------------*/

#include "staticParcelFile.H"
#include "addToRunTimeSelectionTable.H"
#include "IFstream.H"
#include "OFstream.H"
#include "HashSet.H"

#include <sstream>
#include <string>

namespace Foam
{
namespace parcelSources
{
    defineTypeNameAndDebug(staticParcelFile, 0);
    addToRunTimeSelectionTable(parcelSource, staticParcelFile, dictionary);
}
}


void Foam::parcelSources::staticParcelFile::read()
{
    fileName path(file_);
    path.expand();
    if (!path.isAbsolute())
    {
        path = mesh_.time().globalPath()/path;   // the case, also in parallel
    }

    IFstream is(path);
    if (!is.good())
    {
        FatalIOErrorInFunction(coeffs_)
            << "Cannot open parcel file '" << path << "' (keyword 'file' = "
            << file_ << ")" << exit(FatalIOError);
    }

    couplingParcels list;
    labelHashSet tags;
    std::istream& in = is.stdStream();
    std::string line;
    label lineNo = 0;
    while (std::getline(in, line))
    {
        ++lineNo;
        const auto hash = line.find('#');
        if (hash != std::string::npos)
        {
            line.erase(hash);
        }
        std::istringstream ls(line);
        long id;
        if (!(ls >> id))
        {
            continue;   // blank or comment line
        }
        const label tag = label(id);
        double v[9];
        for (double& x : v)
        {
            if (!(ls >> x))
            {
                FatalErrorInFunction
                    << path << ':' << lineNo << ": expected 10 numbers"
                    << " 'id x y z vx vy vz radius Np density', got: "
                    << line.c_str() << exit(FatalError);
            }
        }
        std::string extra;
        if (ls >> extra)
        {
            FatalErrorInFunction
                << path << ':' << lineNo << ": more than 10 columns: "
                << line.c_str() << exit(FatalError);
        }
        const scalar radius = v[6], nParticle = v[7], density = v[8];
        if (!(radius > 0) || !(nParticle > 0) || !(density > 0))
        {
            FatalErrorInFunction
                << path << ':' << lineNo << ": parcel " << tag
                << " needs radius, Np and density > 0, got radius "
                << radius << ", Np " << nParticle << ", density "
                << density << exit(FatalError);
        }
        if (!tags.insert(tag))
        {
            FatalErrorInFunction
                << path << ':' << lineNo << ": duplicate parcel id "
                << tag << exit(FatalError);
        }
        const label i = list.size();
        list.setSize(i + 1);
        list.set
        (
            i, tag, point(v[0], v[1], v[2]), vector(v[3], v[4], v[5]),
            radius, nParticle, density
        );
    }

    const label nRead = list.size();
    if (Pstream::parRun())
    {
        // Keep the parcels whose centre lies in this subdomain
        (void)mesh_.tetBasePtIs();    // collective on first use
        label nMine = 0;
        forAll(list.tag(), i)
        {
            if (mesh_.findCell(list.position()[i]) >= 0)
            {
                list.set
                (
                    nMine++, list.tag()[i], list.position()[i],
                    list.velocity()[i], list.radius()[i],
                    list.nParticle()[i], list.density()[i]
                );
            }
        }
        list.setSize(nMine);
    }
    parcels_ = list;
    Info<< "    staticParcelFile: read " << nRead << " parcels from " << path;
    if (Pstream::parRun())
    {
        Info<< ", " << returnReduce(parcels_.size(), sumOp<label>())
            << " located in the subdomains";
    }
    Info<< endl;
}


Foam::parcelSources::staticParcelFile::staticParcelFile
(
    const fvMesh& mesh,
    const dictionary& dict
)
:
    parcelSource(typeName, mesh, dict),
    file_(coeffs_.getOrDefault<fileName>("file", "constant/parcels"))
{
    read();
}


void Foam::parcelSources::staticParcelFile::receive
(
    couplingParcels& parcels
)
{
    // Static parcels: the same input every step
    parcels = parcels_;
}


void Foam::parcelSources::staticParcelFile::write
(
    const couplingParcels& parcels
) const
{
    // In parallel: processor*/<time>/parcelCoupling, local parcels
    const fileName dir(mesh_.time().timePath());
    mkDir(dir);
    OFstream os(dir/"parcelCoupling");
    os.precision(12);
    os  << "# id cell cellVolume alphac Ksl[kg/s] Ugas_x Ugas_y Ugas_z"
        << " Fdrag_x Fdrag_y Fdrag_z Fexplicit_x Fexplicit_y Fexplicit_z"
        << nl;
    for (label i = 0; i < parcels.size(); ++i)
    {
        const vector Fd(parcels.dragForce(i));
        const vector& Ug = parcels.Ugas()[i];
        const vector& Fe = parcels.Fexplicit()[i];
        os  << parcels.tag()[i] << ' ' << parcels.cell()[i] << ' '
            << parcels.cellVolume()[i] << ' ' << parcels.alphac()[i] << ' '
            << parcels.Ksl()[i] << ' '
            << Ug.x() << ' ' << Ug.y() << ' ' << Ug.z() << ' '
            << Fd.x() << ' ' << Fd.y() << ' ' << Fd.z() << ' '
            << Fe.x() << ' ' << Fe.y() << ' ' << Fe.z() << nl;
    }
}
