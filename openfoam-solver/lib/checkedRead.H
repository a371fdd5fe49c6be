/*---------------------------------------------------------------------------*\
    bgk-cfdem: OpenFOAM side of the CFD-DEM coupling (OpenFOAM v1912)

Description
    Small helpers to read checked scalars from a dictionary.  On bad input
    they raise a FatalIOError naming the dictionary, the keyword, the value
    read and the expected range (dictionary::getCheck does not print the
    value).

\*---------------------------------------------------------------------------*/

#ifndef bgkCheckedRead_H
#define bgkCheckedRead_H

#include "dictionary.H"

namespace Foam
{
namespace bgk
{

//- Read a mandatory scalar in [lo, hi] (open ends if the flags say so)
inline scalar readScalarInRange
(
    const dictionary& dict,
    const word& key,
    const scalar lo,
    const scalar hi,
    const bool openLo = false,
    const bool openHi = false
)
{
    const scalar v = dict.get<scalar>(key);
    const bool okLo = openLo ? (v > lo) : (v >= lo);
    const bool okHi = openHi ? (v < hi) : (v <= hi);
    if (!okLo || !okHi)
    {
        FatalIOErrorInFunction(dict)
            << "Invalid value for keyword '" << key << "': " << v
            << " (expected " << (openLo ? "(" : "[") << lo << ", " << hi
            << (openHi ? ")" : "]") << ") in dictionary " << dict.name()
            << exit(FatalIOError);
    }
    return v;
}

//- Read an optional scalar in [lo, hi] with a default
inline scalar readScalarInRangeOrDefault
(
    const dictionary& dict,
    const word& key,
    const scalar deflt,
    const scalar lo,
    const scalar hi,
    const bool openLo = false,
    const bool openHi = false
)
{
    if (!dict.found(key))
    {
        return deflt;
    }
    return readScalarInRange(dict, key, lo, hi, openLo, openHi);
}

//- Error for an unknown run-time selected type, listing the valid ones
template<class Table>
inline void unknownType
(
    const dictionary& dict,
    const word& key,
    const word& value,
    const Table& table
)
{
    FatalIOErrorInFunction(dict)
        << "Unknown " << key << " '" << value << "' in dictionary "
        << dict.name() << nl << "Valid " << key << " types: "
        << table.sortedToc() << exit(FatalIOError);
}

} // End namespace bgk
} // End namespace Foam

#endif
