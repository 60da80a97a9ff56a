#include "xins/server/admin_core.h"

#include "absl/strings/str_cat.h"

namespace xins::server {

v1::Venue AdminCore::ToProto(const mapstore::Venue& v) const {
  v1::Venue out;
  out.set_id(v.id);
  out.set_name(v.name);
  out.set_description(v.description);
  out.set_created_unix_ms(v.created_unix_ms);
  out.set_updated_unix_ms(v.updated_unix_ms);
  out.set_published_version(v.published_version);
  out.set_active_sessions(sessions_->CountForVenue(v.id));
  return out;
}

absl::StatusOr<v1::Venue> AdminCore::CreateVenue(const v1::CreateVenueRequest& req) {
  if (req.venue().name().empty()) {
    return absl::InvalidArgumentError("venue.name is required");
  }
  mapstore::Venue v;
  v.id = req.venue().id();
  v.name = req.venue().name();
  v.description = req.venue().description();
  auto created = store_->CreateVenue(v);
  if (!created.ok()) return created.status();
  return ToProto(*created);
}

absl::StatusOr<v1::Venue> AdminCore::GetVenue(const v1::GetVenueRequest& req) {
  auto v = store_->GetVenue(req.venue_id());
  if (!v.ok()) return v.status();
  return ToProto(*v);
}

absl::StatusOr<v1::ListVenuesResponse> AdminCore::ListVenues(const v1::ListVenuesRequest& req) {
  auto page = store_->ListVenues(req.page_size(), req.page_token());
  if (!page.ok()) return page.status();
  v1::ListVenuesResponse out;
  for (const auto& v : page->venues) *out.add_venues() = ToProto(v);
  out.set_next_page_token(page->next_page_token);
  return out;
}

absl::StatusOr<v1::Venue> AdminCore::UpdateVenue(const v1::UpdateVenueRequest& req) {
  if (req.venue().name().empty()) {
    return absl::InvalidArgumentError("venue.name is required");
  }
  mapstore::Venue v;
  v.id = req.venue().id();
  v.name = req.venue().name();
  v.description = req.venue().description();
  auto updated = store_->UpdateVenue(v);
  if (!updated.ok()) return updated.status();
  return ToProto(*updated);
}

absl::StatusOr<v1::DeleteVenueResponse> AdminCore::DeleteVenue(
    const v1::DeleteVenueRequest& req) {
  const int pinned = sessions_->CountForVenue(req.venue_id());
  if (pinned > 0 && !req.force()) {
    return absl::FailedPreconditionError(
        absl::StrCat("venue '", req.venue_id(), "' is pinned by ", pinned,
                     " live session(s); retry later or set force=true to end them"));
  }
  if (auto st = store_->DeleteVenue(req.venue_id()); !st.ok()) return st;
  v1::DeleteVenueResponse out;
  if (pinned > 0) {
    out.set_ended_sessions(sessions_->TerminateVenue(
        req.venue_id(),
        absl::UnavailableError(absl::StrCat("venue '", req.venue_id(), "' was deleted"))));
  }
  return out;
}

absl::StatusOr<v1::MapVersion> AdminCore::Publish(const v1::PublishRequest& req) {
  auto version = store_->Publish(req.venue_id(), req.note(), {});
  if (!version.ok()) return version.status();
  v1::MapVersion out;
  out.set_venue_id(version->venue_id);
  out.set_version(version->version);
  out.set_created_unix_ms(version->created_unix_ms);
  out.set_note(version->note);
  return out;
}

absl::StatusOr<v1::ListVersionsResponse> AdminCore::ListVersions(
    const v1::ListVersionsRequest& req) {
  auto versions = store_->ListVersions(req.venue_id());
  if (!versions.ok()) return versions.status();
  v1::ListVersionsResponse out;
  for (const auto& v : *versions) {
    auto* p = out.add_versions();
    p->set_venue_id(v.venue_id);
    p->set_version(v.version);
    p->set_created_unix_ms(v.created_unix_ms);
    p->set_note(v.note);
    p->set_active_sessions(sessions_->CountForVersion(v.venue_id, v.version));
  }
  return out;
}

}  // namespace xins::server
