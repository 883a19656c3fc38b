// Built without LQBENCH_CVXPYGEN_DIR (see CMakeLists.txt): no cvxpygen row.
#include "peer.hpp"
void lqbench::addCvxpygenPeer(PeerList&, double) {}
