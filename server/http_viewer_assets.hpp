#pragma once
// The viewer's static files (server/viewer/, bundled at build time by server/viewer/bundle.sh),
// embedded in srd-server by a CMake-generated source (server/viewer/embed.cmake). Empty when the
// build has no viewer (-DSRD_VIEWER=OFF): the API still serves.

#include <cstddef>
#include <span>
#include <string_view>

namespace srd::server {

struct ViewerAsset {
  std::string_view path;          // URL path, "/index.html", "/vendor/three.module.js", ...
  std::string_view content_type;  // "text/html; charset=utf-8", ...
  std::string_view bytes;
};

std::span<const ViewerAsset> viewer_assets();

}  // namespace srd::server
