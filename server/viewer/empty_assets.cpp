// viewer_assets() of a build without the viewer (-DSRD_VIEWER=OFF): no page, the API still serves.
#include "server/http_viewer_assets.hpp"

namespace srd::server {

std::span<const ViewerAsset> viewer_assets() { return {}; }

}  // namespace srd::server
