/*---------------------------------------------------------------------------*\
    bgk-cfdem: OpenFOAM side of the CFD-DEM coupling (OpenFOAM v1912)

Class
    Foam::tagCellTable

Description
    Last local cell of each parcel tag (the seed of the next search), and
    whether a tag was already seen in the current exchange.  LIGGGHTS tags
    are dense (1 .. number of atoms), so the table is indexed by tag: one
    load per parcel, no hashing and nothing allocated per parcel.  Tags
    above maxTag (a DEM with sparse tags) get no seed and no duplicate
    check; their search starts from the octree.

\*---------------------------------------------------------------------------*/

#ifndef bgkTagCellTable_H
#define bgkTagCellTable_H

#include "label.H"

#include <cstdint>
#include <vector>

namespace Foam
{

class tagCellTable
{
    //- Last cell of each tag (-1: none)
    std::vector<label> cell_;

    //- Exchange in which each tag was last seen
    std::vector<std::uint32_t> pass_;

    //- Current exchange
    std::uint32_t current_ = 0;

public:

    //- Largest tag kept in the table (4e7 tags: 320 MB)
    static constexpr std::int64_t maxTag = 40000000;

    //- Start an exchange (duplicate check)
    void newPass()
    {
        if (++current_ == 0)
        {
            std::fill(pass_.begin(), pass_.end(), 0);
            current_ = 1;
        }
    }

    //- Seed cell of a tag, -1 if unknown
    label seed(const std::int64_t tag) const
    {
        return tag >= 0 && std::size_t(tag) < cell_.size() ? cell_[tag] : -1;
    }

    //- Record the cell of a tag; false if the tag was already recorded in
    //  this exchange (it came twice)
    bool set(const std::int64_t tag, const label cell)
    {
        if (tag < 0 || tag > maxTag)
        {
            return true;
        }
        if (std::size_t(tag) >= cell_.size())
        {
            const std::size_t size =
                std::min<std::size_t>(std::max<std::size_t>(2*tag, 1024), maxTag + 1);
            cell_.resize(size, -1);
            pass_.resize(size, 0);
        }
        if (cell >= 0)
        {
            cell_[tag] = cell;
        }
        if (pass_[tag] == current_)
        {
            return false;
        }
        pass_[tag] = current_;
        return true;
    }
};

} // End namespace Foam

#endif
