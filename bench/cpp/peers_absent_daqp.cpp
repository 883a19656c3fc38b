// Built when DAQP's C sources are not available (see CMakeLists.txt): no DAQP rows.
#include "peer.hpp"
void lqbench::addDaqpPeers(PeerList&, double) {}
