// GET/POST /api/v1/webhooks, GET/DELETE /api/v1/webhooks/{id}, POST /api/v1/webhooks/{id}/test.
#include <boost/beast/http/field.hpp>

#include "api/json_input.hpp"
#include "api/routes/common.hpp"
#include "api/routes/routes.hpp"
#include "storage/audit_log.hpp"
#include "storage/event_log.hpp"
#include "storage/webhook_repository.hpp"

namespace patrol::api {
namespace {

using storage::Role;

constexpr std::size_t kMaxUrlBytes = 2048;
constexpr std::size_t kMaxFilterBytes = 512;
constexpr std::size_t kMaxSecretBytes = 256;
/// Deliveries shown by GET /webhooks/{id}.
constexpr int kRecentDeliveries = 20;

/// A subscription as the API shows it: never the secret, which is shown once, at creation.
nlohmann::json to_json(const storage::Webhook& w) {
  return {{"id", w.id},
          {"url", w.url},
          {"event_types", w.event_types},
          {"active", w.active},
          {"created_at", w.created_at}};
}

nlohmann::json to_json(const storage::Delivery& d) {
  auto opt = [](const auto& v) { return v ? nlohmann::json(*v) : nlohmann::json(nullptr); };
  return {{"id", d.id},
          {"event_seq", d.event.seq},
          {"event_type", d.event.type},
          {"attempts", d.attempts},
          {"next_attempt_at",
           d.delivered_at ? nlohmann::json(nullptr) : nlohmann::json(d.next_attempt_at)},
          {"delivered_at", opt(d.delivered_at)},
          {"last_status", opt(d.last_status)},
          {"last_error", opt(d.last_error)}};
}

/// "alarm.*", "alarm.raised,hardware.fault", "*": comma-separated names of letters,
/// digits, '.', '_' and '-', each optionally ending in ".*".
void check_filter(const std::string& filter) {
  if (filter.empty()) throw invalid_field("event_types", "must name at least one event type");
  std::size_t start = 0;
  while (start <= filter.size()) {
    const auto comma = filter.find(',', start);
    const std::string part =
        filter.substr(start, comma == std::string::npos ? std::string::npos : comma - start);
    bool ok = !part.empty();
    for (const char ch : part) {
      ok = ok && (std::isalnum(static_cast<unsigned char>(ch)) != 0 || ch == '.' || ch == '_' ||
                  ch == '-' || ch == '*');
    }
    const auto star = part.find('*');
    ok = ok && (star == std::string::npos ||
                (star + 1 == part.size() && (part == "*" || part.ends_with(".*"))));
    if (!ok) {
      throw invalid_field("event_types",
                          "'" + part + "' is not an event type or a prefix ending in .*");
    }
    if (comma == std::string::npos) break;
    start = comma + 1;
  }
}

storage::Webhook find_or_404(storage::WebhookRepository& hooks, std::int64_t id) {
  auto hook = hooks.find(id);
  if (!hook) throw not_found("webhook " + std::to_string(id));
  return *hook;
}

}  // namespace

void add_webhook_routes(Router& router, RouteDeps& deps) {
  router.add({http::verb::get, "/api/v1/webhooks", Role::kAdmin, [&deps](RouteContext& c) {
                const PageRequest page = page_request(c.target, c.limits);
                auto all = storage::WebhookRepository(deps.db).list();
                // Newest first and paged by id, as every list of the API.
                storage::Page<storage::Webhook> out;
                for (auto it = all.rbegin(); it != all.rend(); ++it) {
                  if (page.cursor && it->id >= *page.cursor) continue;
                  if (static_cast<int>(out.items.size()) == page.limit) {
                    out.next_cursor = out.items.back().id;
                    break;
                  }
                  out.items.push_back(*it);
                }
                return json_response(
                    c.request, http::status::ok,
                    page_json(out, [](const storage::Webhook& w) { return to_json(w); }));
              }});

  router.add({http::verb::post, "/api/v1/webhooks", Role::kAdmin, [&deps](RouteContext& c) {
                const nlohmann::json body = parse_json_object(c.request, c.limits.max_json_depth);
                JsonFields fields(body);
                storage::Webhook hook;
                hook.url = fields.required_string("url", kMaxUrlBytes);
                hook.event_types =
                    fields.optional_string("event_types", kMaxFilterBytes).value_or("alarm.*");
                const auto secret = fields.optional_string("secret", kMaxSecretBytes);
                fields.reject_unknown();
                check_filter(hook.event_types);
                deps.daemon.check_webhook_destination(hook.url);
                hook.secret = deps.daemon.webhook_secret(secret);
                const storage::Webhook stored =
                    storage::WebhookRepository(deps.db).create(hook, deps.now());
                storage::AuditLog(deps.db).append({0,
                                                   deps.now(),
                                                   c.principal.name,
                                                   "webhook.create",
                                                   "webhook/" + std::to_string(stored.id),
                                                   {{"url", stored.url}}});
                nlohmann::json out = to_json(stored);
                out["secret"] = stored.secret;  // shown this once
                Response res = json_response(c.request, http::status::created, out);
                res.set(http::field::location, "/api/v1/webhooks/" + std::to_string(stored.id));
                return res;
              }});

  router.add({http::verb::get, "/api/v1/webhooks/{id}", Role::kAdmin, [&deps](RouteContext& c) {
                storage::WebhookRepository hooks(deps.db);
                const auto hook = find_or_404(hooks, c.id("id", "webhook"));
                nlohmann::json out = to_json(hook);
                out["deliveries"] = nlohmann::json::array();
                for (const auto& d : hooks.recent(hook.id, kRecentDeliveries))
                  out["deliveries"].push_back(to_json(d));
                return json_response(c.request, http::status::ok, out);
              }});

  router.add({http::verb::delete_, "/api/v1/webhooks/{id}", Role::kAdmin, [&deps](RouteContext& c) {
                const std::int64_t id = c.id("id", "webhook");
                if (!storage::WebhookRepository(deps.db).remove(id))
                  throw not_found("webhook " + std::to_string(id));
                storage::AuditLog(deps.db).append({0,
                                                   deps.now(),
                                                   c.principal.name,
                                                   "webhook.delete",
                                                   "webhook/" + std::to_string(id),
                                                   {}});
                Response res{http::status::no_content, c.request.version()};
                res.keep_alive(c.request.keep_alive());
                res.prepare_payload();
                return res;
              }});

  router.add(
      {http::verb::post, "/api/v1/webhooks/{id}/test", Role::kAdmin, [&deps](RouteContext& c) {
         storage::WebhookRepository hooks(deps.db);
         const auto hook = find_or_404(hooks, c.id("id", "webhook"));
         const auto id = submit_job([&] { return deps.daemon.test_webhook(hook, c.principal); });
         return job_accepted(c.request, id);
       }});
}

}  // namespace patrol::api
