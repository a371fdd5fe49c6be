// bgkcoupling.hpp - umbrella header of the CFD-DEM coupler (C++17, header-only).
// Link with libzmq (e.g. CMake target cppzmq, or -lzmq).  See coupling/PROTOCOL.md.
#pragma once
#include "bgkcoupling/errors.hpp"
#include "bgkcoupling/codec.hpp"
#include "bgkcoupling/access.hpp"
#include "bgkcoupling/transport.hpp"
#include "bgkcoupling/zmq_transport.hpp"
#include "bgkcoupling/channel.hpp"
