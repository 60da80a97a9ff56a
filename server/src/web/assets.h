// The web viewer's files (server/src/web/index.html, viewer.js, viewer.css),
// embedded in the binary at build time (embed.cmake writes web_assets.cc), so
// xinsd serves them with no external resources and no files to install.
#ifndef XINS_SERVER_WEB_ASSETS_H_
#define XINS_SERVER_WEB_ASSETS_H_

#include <cstddef>

namespace xins::server::web {

struct Asset {
  const char* data;
  size_t size;
  const char* content_type;
};

const Asset& IndexHtml();
const Asset& ViewerJs();
const Asset& ViewerCss();

}  // namespace xins::server::web

#endif  // XINS_SERVER_WEB_ASSETS_H_
