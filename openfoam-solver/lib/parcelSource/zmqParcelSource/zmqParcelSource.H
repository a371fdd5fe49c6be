/*---------------------------------------------------------------------------*\
    bgk-cfdem: OpenFOAM side of the CFD-DEM coupling (OpenFOAM v1912)

Class
    Foam::parcelSources::zmqParcelSource

Description
    Parcels from a live DEM (LIGGGHTS) through the bgk coupling protocol
    (coupling/PROTOCOL.md, schema version 2), using the header-only C++
    implementation in coupling/cpp/include.

    Admission: each channel's socket serves the first connection whose
    HELLO carries the run's token, read from the environment variable
    BGK_COUPLING_TOKEN (bgkcfd run-coupled sets it for both codes; not a
    dictionary entry, so that it is never in a file or on a command line).
    Any other connection is refused with an ABORT, logged once (its claimed
    role and channel, never a token) and ignored; the channel goes on
    waiting for its DEM until handshakeTimeout.  Without the variable a
    HELLO without token is admitted (a tcp endpoint is warned about).

    Endpoints are loopback by default: a tcp host that is not 127.0.0.0/8,
    ::1 or localhost (a wildcard *, 0.0.0.0, a network address, a name) is
    refused unless bindAllInterfaces is true, and warned about then.

    One channel per DEM rank; channel c is served by CFD rank c % nProcs,
    which binds its socket.  Every coupling window (couplingInterval DEM
    steps = nSub CFD steps, checked to be an integer at start) the first CFD
    step receives one DEM_TO_CFD snapshot per owned channel, the last CFD
    step of the window answers each with CFD_TO_DEM (Ksl, gas velocity,
    explicit force, cell id, cell volume), computed with the gas state at
    the end of that step.  The parcels are kept unchanged in between.

    Every parcel received is checked before any arithmetic: finite
    position, finite velocity below the speed of light, radius, n_p and
    density finite and > 0, tag a label >= 0; every answer before it is
    sent: Ksl finite and >= 0, gas velocity, force and cell volume finite.
    A bad value ends the run with ABORT naming the channel, step, tag,
    field and value.

    Parallel: a parcel not found in the subdomain of the rank owning its
    channel is sent (mapDistributeBase) to the ranks whose bounding box
    (gathered once at start) contains its centre; the lowest rank that
    finds it there keeps it (the found ranks are combined back on the
    asking rank with minEqOp and sent on to the ranks asked).  Its answer
    goes back through a second map from the owner's parcel list to the
    asking rank's list.  Parcels found on no rank stay on the channel's
    rank and are answered with cell_id -1, Ksl 0, zero gas velocity and
    force, cell volume 0.

    cell_id is the cell index of the undecomposed mesh (cellProcAddressing
    written by decomposePar), hence independent of the decomposition.

    Transports: zmq (live), record (live + every message written to
    recordDirectory), replay (recorded DEM messages, no peer; the answers
    are checked against the recording with replayVerify).

Usage
    In constant/couplingProperties:
    \verbatim
    parcelSource    zmqParcelSource;
    zmqParcelSourceCoeffs
    {
        transport        zmq;                    // zmq | record | replay
        endpoint         "tcp://127.0.0.1:5600"; // base; port + channel
        demRanks         1;          // number of channels (DEM ranks)
        couplingInterval 50;         // DEM steps per exchange
        demTimeStep      1e-4;       // DEM time step [s]
        timeout          30;         // [s] every wait after the handshake
        handshakeTimeout 60;         // [s] default: timeout; both 0.1-86400
        bindAllInterfaces false;     // allow an endpoint beyond loopback
        recordDirectory  "couplingRecord";   // transport record
        replayDirectory  "couplingRecord";   // transport replay
        replayVerify     exact;      // none | header | exact
    }
    \endverbatim

\*---------------------------------------------------------------------------*/

#ifndef zmqParcelSource_H
#define zmqParcelSource_H

#include "parcelSource.H"
#include "boundBox.H"
#include "DynamicList.H"
#include "mapDistributeBase.H"
#include "cellLocator.H"
#include "tagCellTable.H"

#include <memory>
#include <string>
#include <vector>

namespace bgkcoupling
{
    class Channel;
    struct Message;
}

namespace Foam
{
namespace parcelSources
{

class zmqParcelSource
:
    public parcelSource
{
    // Private data

        //- One owned channel
        struct ownedChannel
        {
            int channel;                                  //!< channel number
            std::unique_ptr<bgkcoupling::Channel> link;   //!< protocol state
            std::unique_ptr<bgkcoupling::Message> request; //!< pending request
        };

        //- Transport: zmq | record | replay
        word transport_;

        //- Base endpoint (zmq, record)
        string endpoint_;

        //- Number of DEM ranks = channels
        label demRanks_;

        //- DEM steps per exchange
        label couplingInterval_;

        //- DEM time step [s]
        scalar demTimeStep_;

        //- Timeouts [s]
        scalar timeout_;
        scalar handshakeTimeout_;

        //- An endpoint beyond the loopback interface is allowed
        bool bindAllInterfaces_;

        //- The run's token (BGK_COUPLING_TOKEN), empty: none
        std::string token_;

        //- Record / replay directory (absolute)
        fileName directory_;

        //- Replay check: none | header | exact
        word replayVerify_;

        //- CFD steps per coupling window
        label nSub_;

        //- Sub-step of the current CFD step in its window (-1: before
        //  the time loop)
        label subStep_;

        //- The first window was received before the time loop
        bool initialReceived_;

        //- Channels served by this rank
        std::vector<ownedChannel> channels_;

        //- Step and time of the previous exchange (checks of DEM dt)
        long long prevStep_;
        scalar prevTime_;

        //- Processor bounding boxes (parallel), gathered once
        List<boundBox> procBoxes_;

        //- Undecomposed cell index of every local cell (parallel)
        labelList globalCell_;

        //- Point location, seeded by the previous cell of a tag
        cellLocator locator_;

        //- Last local cell of each tag located on this rank
        tagCellTable tagCells_;

        //- Origin of each parcel handed to the coupling: index of the
        //  channel in channels_ and row of its request; -1 for a parcel
        //  located here for another rank (answered through answerMap_)
        DynamicList<label> originChannel_;
        DynamicList<label> originRow_;

        //- Parallel: the parcels of this rank's channels found on no
        //  subdomain here: channel index and row
        DynamicList<label> awayChannel_;
        DynamicList<label> awayRow_;

        //- Parallel: the answers of the parcels located on other ranks,
        //  from the owner's parcel list to the away list of their channel's
        //  rank
        autoPtr<mapDistributeBase> answerMap_;

        //- The DEM ended the run (BYE)
        bool finished_;


    // Private Member Functions

        //- Read and check the dictionary entries
        void readCoeffs();

        //- Create the channels of this rank and do their handshakes
        void connect();

        //- Receive the DEM snapshots; route parcels to their owners
        void exchangeIn(couplingParcels& parcels);

        //- Parallel: per rank, the indices of the points its bounding box
        //  holds (none for this rank)
        labelListList askedRanks(const UList<point>& position) const;

        //- Parallel: find the ranks of the away parcels; append the
        //  unfound ones and those of other ranks found here to parcels
        //  (n of them set so far); build answerMap_
        void route(couplingParcels& parcels, label& n);

        //- The cell of a tag located this window (the seed of the next);
        //  warns about a tag that came twice
        void record(const label tag, const label celli);

        //- Answer the pending requests (routing answers back)
        void exchangeOut(const couplingParcels& parcels);

        //- ABORT all channels (best effort), then FatalError with text
        [[noreturn]] void fail(const std::string& text);

        //- Check one parcel of a request (finite, in range); ABORT naming
        //  the channel, step, tag, field and value otherwise
        void checkRequest
        (
            std::size_t ci, long long step, std::int64_t tag,
            const double* position, const double* velocity, double radius,
            double nParticle, double density
        );

        //- ABORT: answer row `row` of channel index ci is for another tag
        [[noreturn]] void failRow
        (
            std::size_t ci, label row, label tag, std::int64_t requestTag
        );

        //- Check one answer before it is sent (finite, in range)
        void checkAnswer
        (
            std::size_t ci, label row, label tag, scalar Ksl,
            const vector& Ugas, const vector& Fexplicit, scalar cellVolume
        );

        //- Global (undecomposed) cell id of a local cell, -1 stays -1
        label globalCellId(const label celli) const;

public:

    //- Runtime type information
    TypeName("zmqParcelSource");

    //- Construct from mesh and coupling dictionary
    zmqParcelSource(const fvMesh& mesh, const dictionary& dict);

    //- Destructor: BYE on every open channel
    virtual ~zmqParcelSource();


    // Member Functions

        virtual void receive(couplingParcels& parcels) override;

        virtual void send(const couplingParcels& parcels) override;

        //- Parcels come located (the search seeded by their last cell)
        virtual bool locatesParcels() const override
        {
            return true;
        }
};

} // End namespace parcelSources
} // End namespace Foam

#endif
