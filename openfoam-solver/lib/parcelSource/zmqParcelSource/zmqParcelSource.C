/*---------------------------------------------------------------------------*\
    bgk-cfdem: OpenFOAM side of the CFD-DEM coupling (OpenFOAM v1912)
\*---------------------------------------------------------------------------*/

// The coupling headers first: they are C++17 and must not see OpenFOAM's
// macros.  This file (and the library) is compiled with -std=c++17.
#include "bgkcoupling.hpp"

#include "zmqParcelSource.H"
#include "checkedRead.H"
#include "addToRunTimeSelectionTable.H"
#include "labelIOList.H"
#include "mapDistributeBase.H"
#include "Time.H"

#include <cmath>
#include <limits>

namespace bc = bgkcoupling;

namespace Foam
{
namespace parcelSources
{
    defineTypeNameAndDebug(zmqParcelSource, 0);
    addToRunTimeSelectionTable(parcelSource, zmqParcelSource, dictionary);
}
}


// * * * * * * * * * * * * Private Member Functions  * * * * * * * * * * * //

void Foam::parcelSources::zmqParcelSource::fail(const std::string& text)
{
    for (ownedChannel& c : channels_)
    {
        if (c.link)
        {
            c.link->abort(text);
        }
    }
    FatalErrorInFunction
        << "DEM coupling (zmqParcelSource, CFD rank " << Pstream::myProcNo()
        << "): " << text.c_str() << exit(FatalError);
    std::abort();   // not reached: exit(FatalError) does not return
}


void Foam::parcelSources::zmqParcelSource::readCoeffs()
{
    const wordList transports({"zmq", "record", "replay"});
    if (!transports.found(transport_))
    {
        FatalIOErrorInFunction(coeffs_)
            << "Invalid value for keyword 'transport': " << transport_
            << " (expected one of " << transports << ") in dictionary "
            << coeffs_.name() << exit(FatalIOError);
    }
    const wordList verifies({"none", "header", "exact"});
    if (!verifies.found(replayVerify_))
    {
        FatalIOErrorInFunction(coeffs_)
            << "Invalid value for keyword 'replayVerify': " << replayVerify_
            << " (expected one of " << verifies << ") in dictionary "
            << coeffs_.name() << exit(FatalIOError);
    }
    if (demRanks_ < 1 || couplingInterval_ < 1)
    {
        FatalIOErrorInFunction(coeffs_)
            << "Invalid value for keyword '"
            << (demRanks_ < 1 ? "demRanks" : "couplingInterval") << "': "
            << (demRanks_ < 1 ? demRanks_ : couplingInterval_)
            << " (expected an integer >= 1) in dictionary " << coeffs_.name()
            << exit(FatalIOError);
    }
    if (transport_ != "replay" && endpoint_.empty())
    {
        FatalIOErrorInFunction(coeffs_)
            << "Keyword 'endpoint' is empty in dictionary " << coeffs_.name()
            << exit(FatalIOError);
    }
    if (transport_ != "replay")
    {
        // every channel's endpoint differs from the base in its port only
        const std::string reach = bc::exposure(endpoint_);
        if (!reach.empty() && !bindAllInterfaces_)
        {
            FatalIOErrorInFunction(coeffs_)
                << "Invalid value for keyword 'endpoint': " << endpoint_
                << " (" << reach.c_str() << ", so other machines could"
                << " connect; expected a loopback host (127.0.0.1, ::1,"
                << " localhost) or an ipc:// address, or 'bindAllInterfaces"
                << " true') in dictionary " << coeffs_.name()
                << exit(FatalIOError);
        }
        if (!reach.empty())
        {
            WarningInFunction
                << "endpoint " << endpoint_ << ": " << reach.c_str()
                << " (bindAllInterfaces true): other machines can connect;"
                << (token_.empty()
                    ? " without a token the first to send a HELLO takes a"
                      " channel"
                    : " only a HELLO with this run's token is admitted")
                << endl;
        }
        else if (token_.empty() && endpoint_.rfind("tcp://", 0) == 0)
        {
            WarningInFunction
                << "no " << bc::kTokenVariable << " in the environment: any"
                << " local process that connects to " << endpoint_
                << " first takes a channel (bgkcfd run-coupled sets it)"
                << endl;
        }
    }

    // The coupling window must be a whole number of CFD steps
    const Time& time = mesh_.time();
    if (time.controlDict().getOrDefault<bool>("adjustTimeStep", false))
    {
        FatalIOErrorInFunction(time.controlDict())
            << "zmqParcelSource needs a fixed CFD time step"
            << " (adjustTimeStep no): the coupling window must stay a whole"
            << " number of CFD steps" << exit(FatalIOError);
    }
    const scalar window = couplingInterval_*demTimeStep_;
    const scalar ratio = window/time.deltaTValue();
    nSub_ = label(std::llround(ratio));
    if (nSub_ < 1 || mag(ratio - nSub_) > 1e-6*max(scalar(1), ratio))
    {
        FatalIOErrorInFunction(coeffs_)
            << "Coupling window couplingInterval*demTimeStep = "
            << couplingInterval_ << "*" << demTimeStep_ << " = " << window
            << " s is not a whole number of CFD steps (deltaT "
            << time.deltaTValue() << " s, ratio " << ratio << ")"
            << exit(FatalIOError);
    }
}


void Foam::parcelSources::zmqParcelSource::connect()
{
    const label nCfd = Pstream::nProcs();
    const label me = Pstream::myProcNo();
    auto ctx = std::make_shared<zmq::context_t>(1);

    for (label c = me; c < demRanks_; c += nCfd)
    {
        bc::ChannelConfig cfg;
        cfg.role = bc::Role::Cfd;
        cfg.channel = int(c);
        cfg.dem_ranks = int(demRanks_);
        cfg.cfd_ranks = int(nCfd);
        cfg.cfd_rank = int(me);
        cfg.coupling_interval = int(couplingInterval_);
        cfg.timeout_s = timeout_;
        cfg.handshake_timeout_s = handshakeTimeout_;
        cfg.software = "bgkParcelFoam zmqParcelSource (OpenFOAM v1912)";
        if (transport_ != "replay" && !token_.empty())
        {
            cfg.token = token_;   // a replay has no connections to judge
        }
        cfg.on_refusal = [](const std::string& line)
        {
            Pout<< "zmqParcelSource: " << line.c_str() << endl;
        };

        ownedChannel oc;
        oc.channel = int(c);
        try
        {
            std::unique_ptr<bc::Transport> t;
            if (transport_ == "replay")
            {
                const bc::Verify v =
                    replayVerify_ == "none" ? bc::Verify::None
                  : replayVerify_ == "exact" ? bc::Verify::Exact
                  : bc::Verify::Header;
                t = std::make_unique<bc::ReplayTransport>
                (
                    std::string(directory_), int(c), bc::Role::Cfd, v
                );
            }
            else
            {
                t = std::make_unique<bc::ZmqTransport>
                (
                    bc::channel_endpoint(endpoint_, int(c)), true, ctx,
                    bindAllInterfaces_
                );
                if (transport_ == "record")
                {
                    t = std::make_unique<bc::RecordingTransport>
                    (
                        std::move(t), std::string(directory_), int(c),
                        bc::Role::Cfd
                    );
                }
            }
            oc.link = std::make_unique<bc::Channel>(std::move(t), cfg);
        }
        catch (const std::exception& e)
        {
            fail("channel " + std::to_string(c) + ": " + e.what());
        }
        channels_.push_back(std::move(oc));
    }
    // The transports own the context now: the last one to close terminates
    // it, which flushes a final ABORT before a FatalError ends the process.
    ctx.reset();

    for (ownedChannel& oc : channels_)
    {
        try
        {
            oc.link->handshake();
        }
        catch (const std::exception& e)
        {
            fail("handshake on channel " + std::to_string(oc.channel) + ": "
                + e.what());
        }
        const auto& peer = oc.link->peer_entries();
        const auto sw = peer.find("software");
        Pout<< "zmqParcelSource: channel " << oc.channel << " connected ("
            << (sw == peer.end() ? "?" : sw->second.c_str()) << ")" << endl;
    }
}


Foam::label Foam::parcelSources::zmqParcelSource::globalCellId
(
    const label celli
) const
{
    if (celli < 0 || globalCell_.empty())
    {
        return celli;
    }
    return globalCell_[celli];
}


namespace
{
    // Faster than light is not a parcel velocity: a corrupt or runaway value
    constexpr double speedOfLight = 299792458.0;

    // Physical bounds of what a parcel can be: outside them the drag law,
    // the volume fractions or the gas solve would overflow (a trap), so
    // such a value is refused as corrupt
    constexpr double minRadius = 1e-9, maxRadius = 1.0;         // [m]
    constexpr double maxParticles = 1e20;                        // N_p
    constexpr double maxDensity = 1e5;                           // [kg/m^3]

    // Finite and slower than light, without arithmetic on a NaN or on
    // values whose square overflows (both trap under FOAM_SIGFPE)
    bool slowerThanLight(const double* v)
    {
        for (int d = 0; d < 3; ++d)
        {
            if (!std::isfinite(v[d]) || std::abs(v[d]) >= speedOfLight)
            {
                return false;
            }
        }
        return v[0]*v[0] + v[1]*v[1] + v[2]*v[2] < speedOfLight*speedOfLight;
    }

    bool inRange(const double x, const double lo, const double hi)
    {
        return std::isfinite(x) && x > lo && x <= hi;
    }

    // Every check of checkRequest passed (the common case, without a word
    // of the message it would build)
    inline bool acceptable
    (
        const std::int64_t tag, const double* x, const double* v,
        const double r, const double nParticle, const double density
    )
    {
        return
            tag >= 0 && tag <= std::int64_t(std::numeric_limits<Foam::label>::max())
         && std::isfinite(x[0]) && std::isfinite(x[1]) && std::isfinite(x[2])
         && slowerThanLight(v)
         && std::isfinite(r) && r >= minRadius && r <= maxRadius
         && inRange(nParticle, 0, maxParticles)
         && inRange(density, 0, maxDensity);
    }

    // Every check of checkAnswer passed
    inline bool acceptableAnswer
    (
        const double Ksl, const Foam::vector& Ugas, const Foam::vector& F,
        const double cellVolume
    )
    {
        return
            std::isfinite(Ksl) && Ksl >= 0
         && std::isfinite(Ugas.x()) && std::isfinite(Ugas.y())
         && std::isfinite(Ugas.z())
         && std::isfinite(F.x()) && std::isfinite(F.y()) && std::isfinite(F.z())
         && std::isfinite(cellVolume) && cellVolume >= 0;
    }

    // The columns of a request, read in place (the fields looked up once
    // per message, not per row)
    struct requestColumns
    {
        Foam::label n = 0;
        const std::int64_t* tag = nullptr;
        const double* position = nullptr;
        const double* velocity = nullptr;
        const double* radius = nullptr;
        const double* nParticle = nullptr;
        const double* density = nullptr;

        requestColumns() = default;

        explicit requestColumns(const bgkcoupling::Message& m)
        :
            n(Foam::label(m.parcel_count())),
            tag(m.i64("tag").data()),
            position(m.f64("position").data()),
            velocity(m.f64("velocity").data()),
            radius(m.f64("radius").data()),
            nParticle(m.f64("n_p").data()),
            density(m.f64("density").data())
        {}
    };

    // The columns of a reply, written in place
    struct replyColumns
    {
        const std::int64_t* tag;
        double* ksl;
        double* gasVelocity;
        double* explicitForce;
        std::int64_t* cell;
        double* cellVolume;

        explicit replyColumns(bgkcoupling::Message& r)
        :
            tag(r.i64("tag").data()),
            ksl(r.f64("ksl").data()),
            gasVelocity(r.f64("gas_velocity").data()),
            explicitForce(r.f64("explicit_force").data()),
            cell(r.i64("cell_id").data()),
            cellVolume(r.f64("cell_volume").data())
        {}
    };

    std::string fieldText(const char* field, const double* v, int n)
    {
        std::string s = std::string("'") + field + "' = ";
        for (int d = 0; d < n; ++d)
        {
            s += (d ? " " : "") + bgkcoupling::format_g(v[d]);
        }
        return s;
    }
}


void Foam::parcelSources::zmqParcelSource::checkRequest
(
    const std::size_t ci,
    const long long step,
    const std::int64_t tag,
    const double* position,
    const double* velocity,
    const double radius,
    const double nParticle,
    const double density
)
{
    const char* field = nullptr;
    const double* value = nullptr;
    int components = 1;
    const char* expected = nullptr;
    if (tag < 0 || tag > std::int64_t(std::numeric_limits<label>::max()))
    {
        fail
        (
            "channel " + std::to_string(channels_[ci].channel) + ": tag "
          + std::to_string(tag) + " at step " + std::to_string(step)
          + " does not fit a label >= 0"
        );
    }
    if
    (
        !std::isfinite(position[0]) || !std::isfinite(position[1])
     || !std::isfinite(position[2])
    )
    {
        field = "position"; value = position; components = 3;
        expected = "finite numbers";
    }
    else if (!slowerThanLight(velocity))
    {
        field = "velocity"; value = velocity; components = 3;
        expected = "finite numbers, slower than light";
    }
    else if (!(std::isfinite(radius) && radius >= minRadius && radius <= maxRadius))
    {
        field = "radius"; value = &radius;
        expected = "a radius from 1e-09 to 1 m";
    }
    else if (!inRange(nParticle, 0, maxParticles))
    {
        field = "n_p"; value = &nParticle; expected = "a number > 0 and <= 1e+20";
    }
    else if (!inRange(density, 0, maxDensity))
    {
        field = "density"; value = &density;
        expected = "a density > 0 and <= 1e+05 kg/m^3";
    }
    if (field)
    {
        fail
        (
            "channel " + std::to_string(channels_[ci].channel) + ": parcel "
          + std::to_string(tag) + " at step " + std::to_string(step) + ": "
          + fieldText(field, value, components) + ", expected " + expected
        );
    }
}


void Foam::parcelSources::zmqParcelSource::failRow
(
    const std::size_t ci,
    const label row,
    const label tag,
    const std::int64_t requestTag
)
{
    fail
    (
        "answer row " + std::to_string(row) + " of channel "
      + std::to_string(channels_[ci].channel) + ": tag "
      + std::to_string(tag) + ", request has " + std::to_string(requestTag)
    );
}


void Foam::parcelSources::zmqParcelSource::checkAnswer
(
    const std::size_t ci,
    const label row,
    const label tag,
    const scalar Ksl,
    const vector& Ugas,
    const vector& Fexplicit,
    const scalar cellVolume
)
{
    const char* field = nullptr;
    const double* value = nullptr;
    int components = 1;
    const char* expected = "finite numbers";
    if (!(std::isfinite(Ksl) && Ksl >= 0))
    {
        field = "ksl"; value = &Ksl; expected = "a finite number >= 0";
    }
    else if
    (
        !std::isfinite(Ugas.x()) || !std::isfinite(Ugas.y())
     || !std::isfinite(Ugas.z())
    )
    {
        field = "gas_velocity"; value = Ugas.cdata(); components = 3;
    }
    else if
    (
        !std::isfinite(Fexplicit.x()) || !std::isfinite(Fexplicit.y())
     || !std::isfinite(Fexplicit.z())
    )
    {
        field = "explicit_force"; value = Fexplicit.cdata(); components = 3;
    }
    else if (!(std::isfinite(cellVolume) && cellVolume >= 0))
    {
        field = "cell_volume"; value = &cellVolume;
        expected = "a finite number >= 0";
    }
    if (field)
    {
        fail
        (
            "channel " + std::to_string(channels_[ci].channel) + ": the"
            " answer for parcel " + std::to_string(tag) + " (row "
          + std::to_string(row) + ") at time " + mesh_.time().timeName()
          + " would carry " + fieldText(field, value, components)
          + ", expected " + expected + " (gas solution diverged?)"
        );
    }
}


void Foam::parcelSources::zmqParcelSource::exchangeIn
(
    couplingParcels& parcels
)
{
    // 1. Requests of the owned channels
    bool ended = false;
    for (ownedChannel& oc : channels_)
    {
        try
        {
            auto m = oc.link->recv_parcels();
            if (!m)
            {
                ended = true;
                oc.request.reset();
                continue;
            }
            oc.request = std::make_unique<bc::Message>(std::move(*m));
        }
        catch (const std::exception& e)
        {
            fail("channel " + std::to_string(oc.channel) + ": " + e.what());
        }
    }
    reduce(ended, orOp<bool>());
    if (ended)
    {
        Info<< "zmqParcelSource: the DEM side ended the run (BYE) at time "
            << mesh_.time().timeName() << "; this step is computed with"
            << " the previous parcels, written, and the run stops" << endl;
        finished_ = true;
        const_cast<Time&>(mesh_.time()).setEndTime(mesh_.time().value());
        for (ownedChannel& oc : channels_)
        {
            oc.request.reset();
            oc.link->close();
        }
        return;
    }

    // Step/time of the exchange must advance by one coupling window. A CFD
    // run that starts from a later time than 0 is a restart: its first
    // exchange must then be at that time (a restart pair written at
    // different times would otherwise run on silently out of step). From
    // time 0 the DEM may have run alone before the coupling started.
    for (const ownedChannel& oc : channels_)
    {
        const long long step = oc.request->step;
        const scalar t = oc.request->time;
        const scalar window = couplingInterval_*demTimeStep_;
        if (prevStep_ == std::numeric_limits<long long>::min())
        {
            const scalar t0 = mesh_.time().value();
            if (t0 > 0.5*window && mag(t - t0) > 1e-6*window)
            {
                fail
                (
                    "channel " + std::to_string(oc.channel) + ": first"
                    " exchange at DEM step " + std::to_string(step)
                  + ", time " + bc::format_g(t) + ", but the CFD restarts at"
                    " time " + bc::format_g(t0) + ": both sides must restart"
                    " from the same time (a DEM restart file and a CFD time"
                    " directory written at the same time)"
                );
            }
        }
        else
        {
            if
            (
                step - prevStep_ != couplingInterval_
             || mag((t - prevTime_) - window) > 1e-6*window
            )
            {
                fail
                (
                    "channel " + std::to_string(oc.channel) + ": exchange at"
                    " DEM step " + std::to_string(step) + ", time "
                  + bc::format_g(t) + " after step "
                  + std::to_string(prevStep_) + ", time "
                  + bc::format_g(prevTime_) + ": expected "
                  + std::to_string(couplingInterval_) + " steps and "
                  + bc::format_g(window) + " s (couplingInterval "
                  + std::to_string(couplingInterval_) + " * demTimeStep "
                  + bc::format_g(demTimeStep_) + ")"
                );
            }
        }
    }
    if (!channels_.empty())
    {
        prevStep_ = channels_[0].request->step;
        prevTime_ = channels_[0].request->time;
    }

    // 2. Check, locate locally (seeded by the previous cell of the tag);
    //    the parcels found here go straight into the coupling's list, in
    //    the order of the channels and rows
    label nRows = 0;
    for (const ownedChannel& oc : channels_)
    {
        nRows += label(oc.request->parcel_count());
    }
    parcels.setSize(nRows);
    originChannel_.setSize(nRows);
    originRow_.setSize(nRows);
    awayChannel_.clear();
    awayRow_.clear();
    answerMap_.clear();

    // Seeds of the next exchange, recorded as the parcels are located; a
    // tag twice on this rank (from two channels) is coupled twice, with a
    // warning
    tagCells_.newPass();

    label n = 0;
    for (std::size_t ci = 0; ci < channels_.size(); ++ci)
    {
        const requestColumns c(*channels_[ci].request);
        const long long step = channels_[ci].request->step;
        for (label row = 0; row < c.n; ++row)
        {
            const double* x = c.position + 3*row;
            const double* v = c.velocity + 3*row;
            if
            (
                !acceptable
                (
                    c.tag[row], x, v, c.radius[row], c.nParticle[row],
                    c.density[row]
                )
            )
            {
                checkRequest
                (
                    ci, step, c.tag[row], x, v, c.radius[row],
                    c.nParticle[row], c.density[row]
                );
            }
            const label tag = label(c.tag[row]);
            const point position(x[0], x[1], x[2]);
            const label celli = locator_.find(position, tagCells_.seed(tag));
            if (celli >= 0 || !Pstream::parRun())
            {
                parcels.set
                (
                    n, tag, position, vector(v[0], v[1], v[2]),
                    c.radius[row], c.nParticle[row], c.density[row]
                );
                parcels.cell()[n] = celli;
                record(tag, celli);
                originChannel_[n] = label(ci);
                originRow_[n] = row;
                ++n;
            }
            else
            {
                awayChannel_.append(label(ci));
                awayRow_.append(row);
            }
        }
    }

    // 3. Parallel: the others to the rank that finds them
    if (Pstream::parRun())
    {
        route(parcels, n);
    }
    parcels.setSize(n);
    originChannel_.setSize(n);
    originRow_.setSize(n);
}


void Foam::parcelSources::zmqParcelSource::record
(
    const label tag,
    const label celli
)
{
    if (!tagCells_.set(tag, celli))
    {
        WarningInFunction
            << "tag " << tag << " arrives twice on CFD rank "
            << Pstream::myProcNo() << " (from two channels); both copies are"
            << " coupled" << endl;
    }
}


Foam::labelListList Foam::parcelSources::zmqParcelSource::askedRanks
(
    const UList<point>& position
) const
{
    const label me = Pstream::myProcNo();
    const label nProcs = Pstream::nProcs();
    List<DynamicList<label>> asked(nProcs);
    forAll(position, k)
    {
        for (label proc = 0; proc < nProcs; ++proc)
        {
            if (proc != me && procBoxes_[proc].contains(position[k]))
            {
                asked[proc].append(k);
            }
        }
    }
    labelListList subMap(nProcs);
    forAll(subMap, proc)
    {
        subMap[proc].transfer(asked[proc]);
    }
    return subMap;
}


void Foam::parcelSources::zmqParcelSource::route
(
    couplingParcels& parcels,
    label& n
)
{
    const label me = Pstream::myProcNo();
    const label nProcs = Pstream::nProcs();
    const label nAway = awayRow_.size();

    // The values of the parcels not found here, from their requests
    labelList tag(nAway);
    List<point> position(nAway);
    List<vector> velocity(nAway);
    scalarList radius(nAway), nParticle(nAway), density(nAway);
    {
        List<requestColumns> c;
        c.setSize(label(channels_.size()));
        forAll(c, ci)
        {
            c[ci] = requestColumns(*channels_[ci].request);
        }
        forAll(awayRow_, k)
        {
            const requestColumns& r = c[awayChannel_[k]];
            const label row = awayRow_[k];
            tag[k] = label(r.tag[row]);
            position[k] = point
            (
                r.position[3*row], r.position[3*row + 1], r.position[3*row + 2]
            );
            velocity[k] = vector
            (
                r.velocity[3*row], r.velocity[3*row + 1], r.velocity[3*row + 2]
            );
            radius[k] = r.radius[row];
            nParticle[k] = r.nParticle[row];
            density[k] = r.density[row];
        }
    }

    // Asked: the ranks whose bounding box holds the centre
    const mapDistributeBase askMap(askedRanks(position));

    // The parcels asked about (all values: the rank that owns one needs
    // them), located seeded by the last cell of the tag here
    labelList qTag(tag);
    List<point> qPosition(position);
    List<vector> qVelocity(velocity);
    scalarList qRadius(radius), qParticles(nParticle), qDensity(density);
    askMap.distribute(qTag);
    askMap.distribute(qPosition);
    askMap.distribute(qVelocity);
    askMap.distribute(qRadius);
    askMap.distribute(qParticles);
    askMap.distribute(qDensity);
    labelList qCell(qTag.size());
    labelList owner(qTag.size());
    forAll(qCell, q)
    {
        qCell[q] = locator_.find(qPosition[q], tagCells_.seed(qTag[q]));
        owner[q] = qCell[q] >= 0 ? me : labelMax;
    }

    // The lowest rank that finds a parcel owns it: back to the asking rank
    // (smallest of the answers), then to the ranks asked
    mapDistributeBase::distribute
    (
        Pstream::commsTypes::nonBlocking, List<labelPair>(), nAway,
        askMap.constructMap(), false, askMap.subMap(), false,
        owner, minEqOp<label>(), flipOp(), labelMax
    );
    const labelList awayOwner(owner);
    askMap.distribute(owner);

    // Parcels found by no rank stay here, answered as outside the mesh
    parcels.setSize(n + nAway + qTag.size());
    originChannel_.setSize(parcels.size());
    originRow_.setSize(parcels.size());
    forAll(awayOwner, k)
    {
        if (awayOwner[k] == labelMax)
        {
            parcels.set
            (
                n, tag[k], position[k], velocity[k], radius[k], nParticle[k],
                density[k]
            );
            record(tag[k], -1);
            originChannel_[n] = awayChannel_[k];
            originRow_[n] = awayRow_[k];
            ++n;
        }
    }

    // The parcels this rank owns, in the order of the asking ranks; their
    // answers go back through answerMap_ (parcel list here -> away list
    // there)
    labelListList answerSub(nProcs), answerConstruct(nProcs);
    for (label proc = 0; proc < nProcs; ++proc)
    {
        DynamicList<label> sub;
        for (const label q : askMap.constructMap()[proc])
        {
            if (owner[q] == me)
            {
                parcels.set
                (
                    n, qTag[q], qPosition[q], qVelocity[q], qRadius[q],
                    qParticles[q], qDensity[q]
                );
                parcels.cell()[n] = qCell[q];
                record(qTag[q], qCell[q]);
                originChannel_[n] = -1;
                originRow_[n] = -1;
                sub.append(n);
                ++n;
            }
        }
        answerSub[proc].transfer(sub);

        DynamicList<label> construct;
        for (const label k : askMap.subMap()[proc])
        {
            if (awayOwner[k] == proc)
            {
                construct.append(k);
            }
        }
        answerConstruct[proc].transfer(construct);
    }
    answerMap_.reset
    (
        new mapDistributeBase
        (
            nAway, std::move(answerSub), std::move(answerConstruct)
        )
    );
}


void Foam::parcelSources::zmqParcelSource::exchangeOut
(
    const couplingParcels& parcels
)
{
    if (parcels.size() != originRow_.size())
    {
        fail
        (
            "the coupling returned " + std::to_string(parcels.size())
          + " parcels, " + std::to_string(originRow_.size()) + " were given"
        );
    }

    // Replies: every row is written below (rows of parcels outside the
    // mesh with cell_id -1 and zeros). The rows keep the request's order,
    // so the DEM side matches them by one comparison of the tag columns.
    std::vector<bc::Message> reply;
    std::vector<replyColumns> columns;
    reply.reserve(channels_.size());
    columns.reserve(channels_.size());
    for (ownedChannel& oc : channels_)
    {
        const std::size_t nc = oc.request->parcel_count();
        bc::Message m = oc.link->make_parcels(nc, bc::Fill::None);
        m.step = oc.request->step;
        m.time = oc.request->time;
        const auto tags = oc.request->i64("tag");
        std::copy(tags.begin(), tags.end(), m.i64("tag").begin());
        reply.push_back(std::move(m));
        columns.push_back(replyColumns(reply.back()));
    }
    std::vector<label> written(channels_.size(), 0);

    auto fill = [&](const label ci, const label row, const label tag,
                    const scalar Ksl, const vector& Ug, const vector& F,
                    const label cell, const scalar V)
    {
        const replyColumns& c = columns[ci];
        if (c.tag[row] != tag)
        {
            failRow(ci, row, tag, c.tag[row]);
        }
        if (!acceptableAnswer(Ksl, Ug, F, V))
        {
            checkAnswer(ci, row, tag, Ksl, Ug, F, V);
        }
        c.ksl[row] = Ksl;
        for (direction d = 0; d < 3; ++d)
        {
            c.gasVelocity[3*row + d] = Ug[d];
            c.explicitForce[3*row + d] = F[d];
        }
        c.cell[row] = cell;
        c.cellVolume[row] = V;
        ++written[ci];
    };

    // Answers of the parcels of this rank's channels
    const labelUList& tag = parcels.tag();
    const labelUList& cell = parcels.cell();
    const scalarUList& Ksl = parcels.Ksl();
    const UList<vector>& Ugas = parcels.Ugas();
    const UList<vector>& Fexplicit = parcels.Fexplicit();
    const scalarUList& cellVolume = parcels.cellVolume();
    for (label i = 0; i < parcels.size(); ++i)
    {
        if (originChannel_[i] < 0)
        {
            continue;   // located here for another rank: answered below
        }
        const bool inside = cell[i] >= 0;
        fill
        (
            originChannel_[i], originRow_[i], tag[i],
            inside ? Ksl[i] : 0, inside ? Ugas[i] : Zero,
            inside ? Fexplicit[i] : Zero,
            inside ? globalCellId(cell[i]) : -1,
            inside ? cellVolume[i] : 0
        );
    }

    // Answers of the parcels located on other ranks: to this rank's away
    // list (the owners answer with their own parcels' values)
    if (Pstream::parRun())
    {
        labelList aTag(tag), aCell(cell.size());
        forAll(aCell, i)
        {
            aCell[i] = globalCellId(cell[i]);
        }
        scalarList aKsl(Ksl), aVolume(cellVolume);
        List<vector> aUgas(Ugas), aF(Fexplicit);
        const mapDistributeBase& map = answerMap_();
        map.distribute(aTag);
        map.distribute(aCell);
        map.distribute(aKsl);
        map.distribute(aVolume);
        map.distribute(aUgas);
        map.distribute(aF);
        for (const labelList& answered : map.constructMap())
        {
            for (const label k : answered)
            {
                const bool inside = aCell[k] >= 0;
                fill
                (
                    awayChannel_[k], awayRow_[k], aTag[k],
                    inside ? aKsl[k] : 0, inside ? aUgas[k] : Zero,
                    inside ? aF[k] : Zero, aCell[k],
                    inside ? aVolume[k] : 0
                );
            }
        }
    }

    for (std::size_t ci = 0; ci < channels_.size(); ++ci)
    {
        const label nc = label(channels_[ci].request->parcel_count());
        if (written[ci] != nc)
        {
            fail
            (
                "channel " + std::to_string(channels_[ci].channel) + ": "
              + std::to_string(written[ci]) + " answers for "
              + std::to_string(nc) + " parcels"
            );
        }
        try
        {
            channels_[ci].link->send_parcels(std::move(reply[ci]));
        }
        catch (const std::exception& e)
        {
            fail
            (
                "channel " + std::to_string(channels_[ci].channel) + ": "
              + e.what()
            );
        }
        channels_[ci].request.reset();
    }
}


// * * * * * * * * * * * * * * * * Constructor  * * * * * * * * * * * * * * //

Foam::parcelSources::zmqParcelSource::zmqParcelSource
(
    const fvMesh& mesh,
    const dictionary& dict
)
:
    parcelSource(typeName, mesh, dict),
    transport_(coeffs_.getOrDefault<word>("transport", "zmq")),
    endpoint_(coeffs_.getOrDefault<string>("endpoint", "tcp://127.0.0.1:5600")),
    demRanks_(coeffs_.getOrDefault<label>("demRanks", 1)),
    couplingInterval_(coeffs_.get<label>("couplingInterval")),
    demTimeStep_
    (
        bgk::readScalarInRange(coeffs_, "demTimeStep", 0, GREAT, true, false)
    ),
    timeout_
    (
        bgk::readScalarInRangeOrDefault
        (
            coeffs_, "timeout", 30, bc::kMinTimeout, bc::kMaxTimeout
        )
    ),
    handshakeTimeout_
    (
        bgk::readScalarInRangeOrDefault
        (
            coeffs_, "handshakeTimeout", timeout_, bc::kMinTimeout,
            bc::kMaxTimeout
        )
    ),
    bindAllInterfaces_
    (
        coeffs_.getOrDefault<bool>("bindAllInterfaces", false)
    ),
    token_(),
    directory_(),
    replayVerify_(coeffs_.getOrDefault<word>("replayVerify", "exact")),
    nSub_(1),
    subStep_(0),
    initialReceived_(false),
    channels_(),
    prevStep_(std::numeric_limits<long long>::min()),
    prevTime_(0),
    procBoxes_(),
    globalCell_(),
    locator_(mesh),
    tagCells_(),
    finished_(false)
{
    try
    {
        token_ = bc::token_from_environment().value_or("");
    }
    catch (const std::invalid_argument& e)
    {
        FatalErrorInFunction
            << "environment: " << e.what() << exit(FatalError);
    }
    readCoeffs();

    if (transport_ == "record" || transport_ == "replay")
    {
        const word key
        (
            transport_ == "record" ? "recordDirectory" : "replayDirectory"
        );
        directory_ = coeffs_.get<fileName>(key);
        directory_.expand();
        if (!directory_.isAbsolute())
        {
            directory_ = mesh.time().globalPath()/directory_;
        }
    }

    Info<< "    zmqParcelSource" << nl
        << "        transport         " << transport_ << nl;
    if (transport_ != "replay")
    {
        Info<< "        endpoint          " << endpoint_ << nl
            << "        bindAllInterfaces "
            << (bindAllInterfaces_ ? "true" : "false") << nl
            << "        token             "
            << (token_.empty() ? "none" : "from the environment") << nl;
    }
    if (directory_.size())
    {
        Info<< "        directory         " << directory_ << nl;
    }
    if (transport_ == "replay")
    {
        Info<< "        replayVerify      " << replayVerify_ << nl;
    }
    Info<< "        demRanks          " << demRanks_ << nl
        << "        couplingInterval  " << couplingInterval_ << nl
        << "        demTimeStep       " << demTimeStep_ << " s" << nl
        << "        CFD steps/window  " << nSub_ << nl
        << "        timeout           " << timeout_ << " s" << nl
        << "        handshakeTimeout  " << handshakeTimeout_ << " s" << endl;

    if (Pstream::parRun())
    {
        // polyMesh::findCell builds the tet base points on first use, with
        // a parallel sync: build them now on every rank, since later only
        // the ranks with parcels to locate call findCell
        (void)mesh.tetBasePtIs();

        procBoxes_.setSize(Pstream::nProcs());
        boundBox bb(mesh.bounds());
        bb.inflate(1e-9);
        procBoxes_[Pstream::myProcNo()] = bb;
        Pstream::gatherList(procBoxes_);
        Pstream::scatterList(procBoxes_);

        IOobject io
        (
            "cellProcAddressing",
            mesh.facesInstance(),
            polyMesh::meshSubDir,
            mesh,
            IOobject::MUST_READ,
            IOobject::NO_WRITE,
            false
        );
        if (!io.typeHeaderOk<labelIOList>(true))
        {
            FatalErrorInFunction
                << "zmqParcelSource in parallel needs "
                << io.objectPath() << " (written by decomposePar) to"
                << " answer decomposition-independent cell ids"
                << exit(FatalError);
        }
        globalCell_ = labelIOList(io);
    }

    connect();
}


Foam::parcelSources::zmqParcelSource::~zmqParcelSource()
{
    for (ownedChannel& oc : channels_)
    {
        try
        {
            if (oc.link)
            {
                oc.link->close();   // BYE (at most 1 s), never blocks longer
            }
        }
        catch (...)
        {}
    }
}


// * * * * * * * * * * * * * * * Member Functions  * * * * * * * * * * * * * //

void Foam::parcelSources::zmqParcelSource::receive
(
    couplingParcels& parcels
)
{
    // Index of the step: 0 for the call before the time loop (initial
    // solid fraction, createFields.H), 1, 2, ... in the time loop.  The
    // first window is received by that initial call; window w spans the
    // steps w*nSub + 1 .. (w + 1)*nSub and is answered after its last one.
    const Time& time = mesh_.time();
    const label idx = time.timeIndex() - time.startTimeIndex();
    if (idx <= 0)
    {
        subStep_ = -1;          // no answer before the first step
        if (!initialReceived_)
        {
            exchangeIn(parcels);
            initialReceived_ = true;
        }
        return;
    }
    subStep_ = (idx - 1) % nSub_;
    if (subStep_ == 0 && !finished_ && !(idx == 1 && initialReceived_))
    {
        exchangeIn(parcels);
    }
    // otherwise: the parcels of the window stay as they are
}


void Foam::parcelSources::zmqParcelSource::send
(
    const couplingParcels& parcels
)
{
    if (finished_)
    {
        const_cast<Time&>(mesh_.time()).writeNow();
        return;
    }
    if (subStep_ == nSub_ - 1)
    {
        exchangeOut(parcels);
    }
}


// ************************************************************************* //
