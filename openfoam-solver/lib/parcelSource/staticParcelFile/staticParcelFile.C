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

    DynamicList<couplingParcel> list;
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
        couplingParcel p;
        long id;
        if (!(ls >> id))
        {
            continue;   // blank or comment line
        }
        p.tag = label(id);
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
        p.position = point(v[0], v[1], v[2]);
        p.velocity = vector(v[3], v[4], v[5]);
        p.radius = v[6];
        p.nParticle = v[7];
        p.density = v[8];
        if (!(p.radius > 0) || !(p.nParticle > 0) || !(p.density > 0))
        {
            FatalErrorInFunction
                << path << ':' << lineNo << ": parcel " << p.tag
                << " needs radius, Np and density > 0, got radius "
                << p.radius << ", Np " << p.nParticle << ", density "
                << p.density << exit(FatalError);
        }
        if (!tags.insert(p.tag))
        {
            FatalErrorInFunction
                << path << ':' << lineNo << ": duplicate parcel id "
                << p.tag << exit(FatalError);
        }
        list.append(p);
    }

    const label nRead = list.size();
    if (Pstream::parRun())
    {
        // Keep the parcels whose centre lies in this subdomain
        (void)mesh_.tetBasePtIs();    // collective on first use
        DynamicList<couplingParcel> mine(list.size()/Pstream::nProcs() + 1);
        for (const couplingParcel& p : list)
        {
            if (mesh_.findCell(p.position) >= 0)
            {
                mine.append(p);
            }
        }
        list.transfer(mine);
    }
    parcels_.transfer(list);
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
    DynamicList<couplingParcel>& parcels
)
{
    // Static parcels: the same input every step
    parcels = parcels_;
}


void Foam::parcelSources::staticParcelFile::send
(
    const UList<couplingParcel>& parcels
)
{
    results_ = parcels;
}


void Foam::parcelSources::staticParcelFile::write
(
    const UList<couplingParcel>& parcels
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
    for (const couplingParcel& p : parcels)
    {
        const vector Fd(p.dragForce());
        os  << p.tag << ' ' << p.cell << ' ' << p.cellVolume << ' '
            << p.alphac << ' ' << p.Ksl << ' '
            << p.Ugas.x() << ' ' << p.Ugas.y() << ' ' << p.Ugas.z() << ' '
            << Fd.x() << ' ' << Fd.y() << ' ' << Fd.z() << ' '
            << p.Fexplicit.x() << ' ' << p.Fexplicit.y() << ' '
            << p.Fexplicit.z() << nl;
    }
}
