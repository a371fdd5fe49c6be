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
#include "PstreamBuffers.H"
#include "HashSet.H"
#include "ListOps.H"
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
    DynamicList<couplingParcel>& parcels
)
{
    const label me = Pstream::myProcNo();
    const label nProcs = Pstream::nProcs();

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

    // 2. Unpack, check, locate locally (seeded by the previous cell of the
    //    tag); the parcels found here go straight into the coupling's list
    parcels.clear();
    originProc_.clear();
    originChannel_.clear();
    originRow_.clear();
    // parcels not found here: channel index, row, parcel
    DynamicList<couplingParcel> away;
    DynamicList<label> awayChannel, awayRow;

    // Seeds of the next exchange, recorded as the parcels are located; a
    // tag twice on this rank (from two channels) is coupled twice, with a
    // warning
    tagCells_.newPass();
    auto record = [&](const label tag, const label cell)
    {
        if (!tagCells_.set(tag, cell))
        {
            WarningInFunction
                << "tag " << tag << " arrives twice on CFD rank " << me
                << " (from two channels); both copies are coupled" << endl;
        }
    };

    for (std::size_t ci = 0; ci < channels_.size(); ++ci)
    {
        const bc::Message& m = *channels_[ci].request;
        const std::size_t n = m.parcel_count();
        const std::int64_t* tag = m.i64("tag").data();
        const double* x = m.f64("position").data();
        const double* v = m.f64("velocity").data();
        const double* r = m.f64("radius").data();
        const double* np = m.f64("n_p").data();
        const double* rho = m.f64("density").data();
        parcels.reserve(parcels.size() + label(n));
        for (std::size_t i = 0; i < n; ++i)
        {
            checkRequest(ci, m.step, tag[i], x + 3*i, v + 3*i, r[i], np[i], rho[i]);
            couplingParcel p;
            p.tag = label(tag[i]);
            p.position = point(x[3*i], x[3*i + 1], x[3*i + 2]);
            p.velocity = vector(v[3*i], v[3*i + 1], v[3*i + 2]);
            p.radius = r[i];
            p.nParticle = np[i];
            p.density = rho[i];
            p.cell = locator_.find(p.position, tagCells_.seed(p.tag));
            if (p.cell >= 0 || !Pstream::parRun())
            {
                record(p.tag, p.cell);
                parcels.append(p);
                originProc_.append(me);
                originChannel_.append(label(ci));
                originRow_.append(label(i));
            }
            else
            {
                away.append(p);
                awayChannel.append(label(ci));
                awayRow.append(label(i));
            }
        }
    }

    sentRows_.setSize(nProcs);
    sentChannels_.setSize(nProcs);
    for (label proc = 0; proc < nProcs; ++proc)
    {
        sentRows_[proc].clear();
        sentChannels_[proc].clear();
    }

    if (Pstream::parRun())
    {
        // 3. Ask the processors whose box holds the point
        List<DynamicList<label>> asked(nProcs);     // indices into away
        {
            PstreamBuffers pb(Pstream::commsTypes::nonBlocking);
            List<DynamicList<point>> pos(nProcs);
            List<DynamicList<label>> tags(nProcs);
            forAll(away, k)
            {
                for (label proc = 0; proc < nProcs; ++proc)
                {
                    if (proc != me && procBoxes_[proc].contains(away[k].position))
                    {
                        asked[proc].append(k);
                        pos[proc].append(away[k].position);
                        tags[proc].append(away[k].tag);
                    }
                }
            }
            for (label proc = 0; proc < nProcs; ++proc)
            {
                if (proc != me && asked[proc].size())
                {
                    UOPstream os(proc, pb);
                    os << pos[proc] << tags[proc];
                }
            }
            labelList sizes;
            pb.finishedSends(sizes);

            // 4. Locate the points asked for; reply found yes/no
            PstreamBuffers pb2(Pstream::commsTypes::nonBlocking);
            for (label proc = 0; proc < nProcs; ++proc)
            {
                if (proc == me || !sizes[proc])
                {
                    continue;
                }
                UIPstream is(proc, pb);
                List<point> qp(is);
                labelList qt(is);
                boolList found(qp.size());
                forAll(qp, k)
                {
                    found[k] = locator_.find(qp[k], tagCells_.seed(qt[k])) >= 0;
                }
                UOPstream os(proc, pb2);
                os << found;
            }
            labelList sizes2;
            pb2.finishedSends(sizes2);

            labelList owner(away.size(), -1);
            for (label proc = 0; proc < nProcs; ++proc)
            {
                if (proc == me || !sizes2[proc])
                {
                    continue;
                }
                UIPstream is(proc, pb2);
                boolList found(is);
                forAll(found, k)
                {
                    const label a = asked[proc][k];
                    if (found[k] && (owner[a] < 0 || proc < owner[a]))
                    {
                        owner[a] = proc;
                    }
                }
            }

            // 5. Send each parcel to its owner; keep the unowned ones here
            PstreamBuffers pb3(Pstream::commsTypes::nonBlocking);
            List<DynamicList<couplingParcel>> out(nProcs);
            forAll(away, k)
            {
                const label o = owner[k];
                if (o < 0)
                {
                    record(away[k].tag, -1);
                    parcels.append(away[k]);        // outside the mesh
                    originProc_.append(me);
                    originChannel_.append(awayChannel[k]);
                    originRow_.append(awayRow[k]);
                }
                else
                {
                    out[o].append(away[k]);
                    sentChannels_[o].append(awayChannel[k]);
                    sentRows_[o].append(awayRow[k]);
                }
            }
            for (label proc = 0; proc < nProcs; ++proc)
            {
                if (proc == me || out[proc].empty())
                {
                    continue;
                }
                const label n = out[proc].size();
                labelList tg(n);
                pointField xp(n);
                vectorField up(n);
                scalarField rp(n), npp(n), rhop(n);
                forAll(out[proc], k)
                {
                    const couplingParcel& p = out[proc][k];
                    tg[k] = p.tag;
                    xp[k] = p.position;
                    up[k] = p.velocity;
                    rp[k] = p.radius;
                    npp[k] = p.nParticle;
                    rhop[k] = p.density;
                }
                UOPstream os(proc, pb3);
                os << tg << xp << up << rp << npp << rhop;
            }
            labelList sizes3;
            pb3.finishedSends(sizes3);
            for (label proc = 0; proc < nProcs; ++proc)
            {
                if (proc == me || !sizes3[proc])
                {
                    continue;
                }
                UIPstream is(proc, pb3);
                labelList tg(is);
                pointField xp(is);
                vectorField up(is);
                scalarField rp(is), npp(is), rhop(is);
                forAll(tg, k)
                {
                    couplingParcel p;
                    p.tag = tg[k];
                    p.position = xp[k];
                    p.velocity = up[k];
                    p.radius = rp[k];
                    p.nParticle = npp[k];
                    p.density = rhop[k];
                    p.cell = locator_.find(p.position, tagCells_.seed(p.tag));
                    record(p.tag, p.cell);
                    parcels.append(p);
                    originProc_.append(proc);
                    originChannel_.append(-1);
                    originRow_.append(k);
                }
            }
        }
    }

}


void Foam::parcelSources::zmqParcelSource::exchangeOut
(
    const UList<couplingParcel>& parcels
)
{
    const label me = Pstream::myProcNo();
    const label nProcs = Pstream::nProcs();

    if (parcels.size() != originProc_.size())
    {
        fail
        (
            "the coupling returned " + std::to_string(parcels.size())
          + " parcels, " + std::to_string(originProc_.size()) + " were given"
        );
    }

    // Replies, zero-filled: rows not set below stay 'outside the mesh'.
    // The rows keep the request's order, so the DEM side matches them by
    // one comparison of the tag columns.
    struct replyColumns
    {
        const std::int64_t* tag;
        double* ksl;
        double* gasVelocity;
        double* explicitForce;
        std::int64_t* cell;
        double* cellVolume;
    };
    std::vector<bc::Message> reply;
    std::vector<replyColumns> columns;
    reply.reserve(channels_.size());
    columns.reserve(channels_.size());
    for (ownedChannel& oc : channels_)
    {
        bc::Message m = oc.link->make_parcels(oc.request->parcel_count());
        m.step = oc.request->step;
        m.time = oc.request->time;
        const auto tags = oc.request->i64("tag");
        std::copy(tags.begin(), tags.end(), m.i64("tag").begin());
        std::fill(m.i64("cell_id").begin(), m.i64("cell_id").end(), -1);
        reply.push_back(std::move(m));
        bc::Message& r = reply.back();
        columns.push_back
        ({
            r.i64("tag").data(), r.f64("ksl").data(),
            r.f64("gas_velocity").data(), r.f64("explicit_force").data(),
            r.i64("cell_id").data(), r.f64("cell_volume").data()
        });
    }

    auto fill = [&](const label ci, const label row, const label tag,
                    const scalar Ksl, const vector& Ug, const vector& F,
                    const label cell, const scalar V)
    {
        const replyColumns& c = columns[ci];
        if (c.tag[row] != tag)
        {
            fail
            (
                "answer row " + std::to_string(row) + " of channel "
              + std::to_string(channels_[ci].channel) + ": tag "
              + std::to_string(tag) + ", request has "
              + std::to_string(c.tag[row])
            );
        }
        checkAnswer(ci, row, tag, Ksl, Ug, F, V);
        c.ksl[row] = Ksl;
        for (direction d = 0; d < 3; ++d)
        {
            c.gasVelocity[3*row + d] = Ug[d];
            c.explicitForce[3*row + d] = F[d];
        }
        c.cell[row] = cell;
        c.cellVolume[row] = V;
    };

    // Answers of imported parcels go back to their origin rank
    List<DynamicList<label>> backRow(nProcs);
    List<DynamicList<scalar>> backK(nProcs), backV(nProcs);
    List<DynamicList<vector>> backU(nProcs), backF(nProcs);
    List<DynamicList<label>> backCell(nProcs), backTag(nProcs);

    forAll(parcels, i)
    {
        const couplingParcel& p = parcels[i];
        const bool inside = p.cell >= 0;
        const scalar K = inside ? p.Ksl : 0;
        const vector U = inside ? p.Ugas : Zero;
        const vector F = inside ? p.Fexplicit : Zero;
        const label cell = inside ? globalCellId(p.cell) : -1;
        const scalar V = inside ? p.cellVolume : 0;
        const label o = originProc_[i];
        if (o == me)
        {
            fill(originChannel_[i], originRow_[i], p.tag, K, U, F, cell, V);
        }
        else
        {
            backRow[o].append(originRow_[i]);
            backTag[o].append(p.tag);
            backK[o].append(K);
            backU[o].append(U);
            backF[o].append(F);
            backCell[o].append(cell);
            backV[o].append(V);
        }
    }

    if (Pstream::parRun())
    {
        PstreamBuffers pb(Pstream::commsTypes::nonBlocking);
        for (label proc = 0; proc < nProcs; ++proc)
        {
            if (proc != me && backRow[proc].size())
            {
                UOPstream os(proc, pb);
                os << backRow[proc] << backTag[proc] << backK[proc]
                   << backU[proc] << backF[proc] << backCell[proc]
                   << backV[proc];
            }
        }
        labelList sizes;
        pb.finishedSends(sizes);
        for (label proc = 0; proc < nProcs; ++proc)
        {
            if (proc == me || !sizes[proc])
            {
                continue;
            }
            UIPstream is(proc, pb);
            labelList row(is), tag(is);
            scalarField K(is);
            vectorField U(is), F(is);
            labelList cell(is);
            scalarField V(is);
            if (row.size() != sentRows_[proc].size())
            {
                fail
                (
                    std::to_string(row.size()) + " answers from CFD rank "
                  + std::to_string(proc) + " for "
                  + std::to_string(sentRows_[proc].size()) + " parcels sent"
                );
            }
            forAll(row, k)
            {
                // row = index in the list sent to proc
                fill
                (
                    sentChannels_[proc][row[k]], sentRows_[proc][row[k]],
                    tag[k], K[k], U[k], F[k], cell[k], V[k]
                );
            }
        }
    }

    for (std::size_t ci = 0; ci < channels_.size(); ++ci)
    {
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
    DynamicList<couplingParcel>& parcels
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
    const UList<couplingParcel>& parcels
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
