// SPDX-License-Identifier: Apache-2.0
// PlcServer: the Modbus thread, its sockets, and the messages the daemon posts to it.
#include "protocol/plc_server.hpp"

#include <arpa/inet.h>
#include <fcntl.h>
#include <modbus/modbus.h>
#include <netinet/in.h>
#include <netinet/tcp.h>
#include <poll.h>
#include <sys/eventfd.h>
#include <sys/socket.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cstring>
#include <deque>
#include <list>
#include <mutex>
#include <thread>
#include <variant>

#include "protocol/ip_allowlist.hpp"
#include "protocol/mbap_framer.hpp"
#include "protocol/plc_protocol.hpp"

namespace labelpose::protocol {

namespace {

using Clock = std::chrono::steady_clock;

struct Captured {
  std::uint16_t request_id;
};
struct CameraError {
  bool on;
};
struct Recipe {
  std::uint16_t number;
};
using Message = std::variant<LocateOutcome, Captured, CameraError, Recipe>;

/// Messages waiting for the Modbus thread. Outcomes come once per request, so a small bound only
/// guards against a runaway caller; the oldest message is dropped when it is exceeded.
constexpr std::size_t kMaxInbox = 256;

struct Connection {
  int fd = -1;
  ClientAccess access = ClientAccess::kReadWrite;
  MbapFramer framer;
  Clock::time_point last_rx;
};

}  // namespace

class PlcServerImpl {
 public:
  PlcServerImpl(ModbusOptions options, PlcHandler& handler)
      : options_(std::move(options)), handler_(handler) {}
  ~PlcServerImpl() { stop(); }

  Status start();
  void stop();
  void post(Message message);
  [[nodiscard]] int bound_port() const { return bound_port_.load(); }
  [[nodiscard]] PlcServerCounters counters() const;

 private:
  void run();
  void accept_clients();
  /// Reads what is there; false when the connection must be closed.
  bool serve(Connection& c);
  void close_connection(Connection& c);
  void drain_inbox();

  ModbusOptions options_;
  PlcHandler& handler_;
  modbus_t* ctx_ = nullptr;
  int listen_fd_ = -1;
  int wake_fd_ = -1;
  std::thread thread_;
  std::atomic<bool> stopping_{false};
  std::atomic<int> bound_port_{0};

  std::mutex inbox_mutex_;
  std::deque<Message> inbox_;

  // Owned by the Modbus thread once started.
  std::unique_ptr<PlcProtocol> protocol_;
  ClientPolicy policy_;
  std::list<Connection> connections_;
  modbus_mapping_t mapping_{};

  std::atomic<std::uint64_t> clients_{0}, accepted_{0}, rejected_{0}, requests_{0}, malformed_{0},
      refused_writes_{0}, idle_timeouts_{0}, commands_{0};
};

Status PlcServerImpl::start() {
  if (thread_.joinable()) return Status::Fail("modbus server already started");
  if (auto st = options_.validate(); !st) return st;
  auto policy = ClientPolicy::make(options_.allow, options_.readonly_allow);
  if (!policy) return Status::Fail(policy.error());
  policy_ = *policy;
  protocol_ = std::make_unique<PlcProtocol>(options_, handler_);

  // libmodbus reads and writes registers through a mapping; ours points at the protocol's own
  // register image so there is one copy of the truth.
  mapping_ = modbus_mapping_t{};
  mapping_.nb_registers = reg::kMapSize;
  mapping_.start_registers = 0;
  mapping_.tab_registers = protocol_->registers().data();

  const std::string where = options_.listen + ":" + std::to_string(options_.port);
  ctx_ = modbus_new_tcp(options_.listen.c_str(), options_.port);
  if (ctx_ == nullptr)
    return Status::Fail("modbus: cannot create a TCP context for " + where + ": " +
                        modbus_strerror(errno));
  listen_fd_ = modbus_tcp_listen(ctx_, 16);
  if (listen_fd_ < 0) {
    const std::string why = modbus_strerror(errno);
    modbus_free(ctx_);
    ctx_ = nullptr;
    return Status::Fail("modbus: cannot listen on " + where + ": " + why);
  }
  fcntl(listen_fd_, F_SETFL, fcntl(listen_fd_, F_GETFL) | O_NONBLOCK);
  fcntl(listen_fd_, F_SETFD, FD_CLOEXEC);
  sockaddr_in bound{};
  socklen_t len = sizeof bound;
  if (getsockname(listen_fd_, reinterpret_cast<sockaddr*>(&bound), &len) == 0)
    bound_port_ = ntohs(bound.sin_port);
  {
    std::lock_guard lock(inbox_mutex_);
    wake_fd_ = eventfd(0, EFD_NONBLOCK | EFD_CLOEXEC);
  }
  if (wake_fd_ < 0) {
    ::close(listen_fd_);
    listen_fd_ = -1;
    modbus_free(ctx_);
    ctx_ = nullptr;
    return Status::Fail(std::string("modbus: eventfd: ") + std::strerror(errno));
  }
  stopping_ = false;
  thread_ = std::thread([this] { run(); });
  return Status::Ok();
}

void PlcServerImpl::stop() {
  if (!thread_.joinable()) return;
  stopping_ = true;
  const std::uint64_t one = 1;
  [[maybe_unused]] auto n = ::write(wake_fd_, &one, sizeof one);
  thread_.join();
  for (auto& c : connections_) ::close(c.fd);
  connections_.clear();
  clients_ = 0;
  ::close(listen_fd_);
  listen_fd_ = -1;
  {
    std::lock_guard lock(inbox_mutex_);
    ::close(wake_fd_);
    wake_fd_ = -1;
  }
  modbus_free(ctx_);
  ctx_ = nullptr;
}

void PlcServerImpl::post(Message message) {
  // The wake-up is written under the lock so a post racing stop() never writes to a closed fd.
  std::lock_guard lock(inbox_mutex_);
  if (inbox_.size() >= kMaxInbox) inbox_.pop_front();
  inbox_.push_back(std::move(message));
  if (wake_fd_ >= 0) {
    const std::uint64_t one = 1;
    [[maybe_unused]] auto n = ::write(wake_fd_, &one, sizeof one);
  }
}

PlcServerCounters PlcServerImpl::counters() const {
  PlcServerCounters c;
  c.clients = clients_;
  c.accepted = accepted_;
  c.rejected = rejected_;
  c.requests = requests_;
  c.malformed_frames = malformed_;
  c.refused_writes = refused_writes_;
  c.idle_timeouts = idle_timeouts_;
  c.commands = commands_;
  return c;
}

void PlcServerImpl::drain_inbox() {
  std::deque<Message> messages;
  {
    std::lock_guard lock(inbox_mutex_);
    messages.swap(inbox_);
  }
  for (auto& m : messages) {
    if (auto* o = std::get_if<LocateOutcome>(&m)) {
      protocol_->apply_outcome(*o);
    } else if (auto* c = std::get_if<Captured>(&m)) {
      protocol_->apply_captured(c->request_id);
    } else if (auto* e = std::get_if<CameraError>(&m)) {
      protocol_->set_camera_error(e->on);
    } else if (auto* r = std::get_if<Recipe>(&m)) {
      protocol_->set_recipe(r->number);
    }
  }
}

void PlcServerImpl::accept_clients() {
  for (;;) {
    sockaddr_in peer{};
    socklen_t len = sizeof peer;
    const int fd =
        accept4(listen_fd_, reinterpret_cast<sockaddr*>(&peer), &len, SOCK_NONBLOCK | SOCK_CLOEXEC);
    if (fd < 0) return;  // EAGAIN: no more; other errors: try again on the next wake-up
    const ClientAccess access = peer.sin_family == AF_INET
                                    ? policy_.classify(ntohl(peer.sin_addr.s_addr))
                                    : ClientAccess::kRefused;
    if (access == ClientAccess::kRefused ||
        connections_.size() >= static_cast<std::size_t>(options_.max_clients)) {
      // Counted before the close so whoever sees the close also sees the count.
      ++rejected_;
      ::close(fd);
      continue;
    }
    // Replies are small and latency matters more than packet count.
    const int on = 1;
    setsockopt(fd, IPPROTO_TCP, TCP_NODELAY, &on, sizeof on);
    connections_.push_back(Connection{fd, access, MbapFramer{}, Clock::now()});
    ++accepted_;
    clients_ = connections_.size();
  }
}

bool PlcServerImpl::serve(Connection& c) {
  std::uint8_t buffer[1024];
  const ssize_t n = ::recv(c.fd, buffer, sizeof buffer, 0);
  if (n == 0) return false;
  if (n < 0) return errno == EAGAIN || errno == EWOULDBLOCK || errno == EINTR;
  c.last_rx = Clock::now();
  c.framer.feed({buffer, static_cast<std::size_t>(n)});
  for (;;) {
    const auto next = c.framer.next();
    if (next == MbapFramer::Next::kNeedMore) return true;
    if (next == MbapFramer::Next::kMalformed) {
      ++malformed_;
      return false;
    }
    // libmodbus may read a few bytes past a short PDU; give it a full-size, zeroed buffer.
    std::uint8_t adu[kMaxAduBytes] = {};
    const auto frame = c.framer.frame();
    std::copy(frame.begin(), frame.end(), adu);
    const auto verdict = protocol_->handle_request(frame, c.access);
    commands_ = protocol_->commands();
    refused_writes_ = protocol_->refused_writes();
    if (verdict.action == RequestVerdict::Action::kClose) {
      ++malformed_;
      return false;
    }
    modbus_set_socket(ctx_, c.fd);
    const int sent = verdict.action == RequestVerdict::Action::kReply
                         ? modbus_reply(ctx_, adu, static_cast<int>(frame.size()), &mapping_)
                         : modbus_reply_exception(ctx_, adu, verdict.exception_code);
    ++requests_;
    // A client that does not read its replies until the socket buffer is full is dropped.
    if (sent < 0) return false;
  }
}

void PlcServerImpl::close_connection(Connection& c) {
  ::close(c.fd);
  c.fd = -1;
}

void PlcServerImpl::run() {
  auto next_heartbeat = Clock::now() + std::chrono::seconds(1);
  const auto idle_timeout = std::chrono::seconds(options_.idle_timeout_s);
  std::vector<pollfd> fds;
  while (!stopping_) {
    const auto now = Clock::now();
    while (now >= next_heartbeat) {
      protocol_->heartbeat_tick();
      next_heartbeat += std::chrono::seconds(1);
    }
    auto deadline = next_heartbeat;
    if (options_.idle_timeout_s > 0) {
      for (auto it = connections_.begin(); it != connections_.end();) {
        if (now - it->last_rx >= idle_timeout) {
          ++idle_timeouts_;
          ::close(it->fd);
          it = connections_.erase(it);
        } else {
          deadline = std::min(deadline, it->last_rx + idle_timeout);
          ++it;
        }
      }
      clients_ = connections_.size();
    }

    fds.clear();
    fds.push_back({wake_fd_, POLLIN, 0});
    fds.push_back({listen_fd_, POLLIN, 0});
    for (const auto& c : connections_) fds.push_back({c.fd, POLLIN, 0});
    const auto wait_ms =
        std::chrono::ceil<std::chrono::milliseconds>(deadline - Clock::now()).count();
    const int ready = ::poll(fds.data(), fds.size(), static_cast<int>(std::max<long>(wait_ms, 0)));
    if (ready < 0 && errno != EINTR) break;
    if (ready > 0 && (fds[0].revents & POLLIN)) {
      std::uint64_t count = 0;
      [[maybe_unused]] auto n = ::read(wake_fd_, &count, sizeof count);
    }
    drain_inbox();
    if (ready <= 0) continue;
    // Requests from the clients that were polled; new connections are polled next round.
    std::size_t i = 2;
    for (auto it = connections_.begin(); it != connections_.end(); ++i) {
      const short revents = fds[i].revents;
      bool keep = true;
      if (revents & (POLLIN | POLLHUP | POLLERR)) keep = serve(*it);
      if (!keep) {
        close_connection(*it);
        it = connections_.erase(it);
      } else {
        ++it;
      }
      // Outcomes posted while we served a request are applied before the next client's turn.
      drain_inbox();
    }
    clients_ = connections_.size();
    if (fds[1].revents & POLLIN) accept_clients();
  }
}

PlcServer::PlcServer(ModbusOptions options, PlcHandler& handler)
    : impl_(std::make_unique<PlcServerImpl>(std::move(options), handler)) {}
PlcServer::~PlcServer() { stop(); }
Status PlcServer::start() { return impl_->start(); }
void PlcServer::stop() { impl_->stop(); }
int PlcServer::bound_port() const { return impl_->bound_port(); }
void PlcServer::publish_captured(std::uint16_t request_id) { impl_->post(Captured{request_id}); }
void PlcServer::publish_outcome(const LocateOutcome& outcome) { impl_->post(outcome); }
void PlcServer::set_camera_error(bool camera_error) { impl_->post(CameraError{camera_error}); }
void PlcServer::set_recipe(std::uint16_t recipe_number) { impl_->post(Recipe{recipe_number}); }
PlcServerCounters PlcServer::counters() const { return impl_->counters(); }

}  // namespace labelpose::protocol
