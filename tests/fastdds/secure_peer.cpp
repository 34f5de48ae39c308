// secure_peer: an independent DDS peer for flystand's integration tests, written against Debian's
// Fast DDS 2.9 (apt-get install libfastrtps-dev; built with DDS Security). It reads or writes the
// stand's ROS 2 topics as plain DDS (rt/<ns>/..., CDR little endian), with or without an SROS2 enclave,
// and prints one JSON object line on stdout at the end; Fast DDS's log and diagnostics go to stderr.
//
// Build: g++ -std=c++17 -O1 secure_peer.cpp -o secure_peer -lfastrtps -lfastcdr
// Usage: secure_peer [--domain N] [--namespace /fly] [--enclave DIR] [--timeout S] [--frame-id F] [--verbose] MODE ARGS
//   listen SECONDS             read rt/NS/wing_angle (sensor_msgs/JointState) for SECONDS from its first
//                              sample, which it waits up to --timeout seconds for (none: it stops then)
//   setpoint YAW_NM SECONDS    write rt/NS/torque_setpoint (Vector3Stamped, vector.z = YAW_NM, header.frame_id
//                              = --frame-id, default body) at 10 Hz
//   command AMPLITUDE_M SECONDS  write rt/NS/drive/command (DriveCommand SET_AMPLITUDE, header.frame_id =
//                              --frame-id) at 10 Hz
// Writers first wait up to --timeout seconds (default 10) for a matched reader, the listener for its first
// sample: secured discovery (a handshake and a key exchange with every participant) takes seconds under load. Exit 0 when the mode
// ran (the numbers tell what matched), 2 on bad arguments, 1 when the participant or an entity could
// not be created (the reason, e.g. a security error from Fast DDS's log, is on stderr).
// --domain defaults to $ROS_DOMAIN_ID, else 0. --enclave DIR holds the SROS2 files (identity_ca.cert.pem,
// cert.pem, key.pem, permissions_ca.cert.pem, governance.p7s, permissions.p7s).

#include <fastcdr/Cdr.h>
#include <fastcdr/FastBuffer.h>
#include <fastcdr/exceptions/Exception.h>
#include <fastdds/dds/domain/DomainParticipant.hpp>
#include <fastdds/dds/domain/DomainParticipantFactory.hpp>
#include <fastdds/dds/domain/DomainParticipantListener.hpp>
#include <fastdds/dds/log/Log.hpp>
#include <fastdds/dds/publisher/DataWriter.hpp>
#include <fastdds/dds/publisher/DataWriterListener.hpp>
#include <fastdds/dds/publisher/Publisher.hpp>
#include <fastdds/dds/subscriber/DataReader.hpp>
#include <fastdds/dds/subscriber/DataReaderListener.hpp>
#include <fastdds/dds/subscriber/SampleInfo.hpp>
#include <fastdds/dds/subscriber/Subscriber.hpp>
#include <fastdds/dds/topic/TopicDataType.hpp>
#include <fastdds/rtps/transport/UDPv4TransportDescriptor.h>
#include <fastrtps/utils/IPLocator.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <climits>
#include <condition_variable>
#include <cstdlib>
#include <iostream>
#include <mutex>
#include <set>
#include <sstream>
#include <stdexcept>
#include <string>
#include <thread>
#include <unistd.h>
#include <vector>

using namespace eprosima::fastdds::dds;
using eprosima::fastcdr::Cdr;
using eprosima::fastcdr::FastBuffer;
using eprosima::fastrtps::rtps::SerializedPayload_t;
using eprosima::fastrtps::rtps::InstanceHandle_t;
using eprosima::fastrtps::rtps::ParticipantDiscoveryInfo;
using Clock = std::chrono::steady_clock;

static std::mutex stderr_mutex;  // Fast DDS's log thread and the listeners both write lines to stderr
static void note(const std::string& line) {
    std::lock_guard<std::mutex> lock(stderr_mutex);
    std::cerr << "secure_peer: " << line << "\n";
}

// ---- ROS 2 messages as plain structs, serialized field by field in .msg order (XCDR1) ----
struct Header { int32_t sec = 0; uint32_t nanosec = 0; std::string frame_id; };
static void put(Cdr& c, const Header& h) { c << h.sec << h.nanosec << h.frame_id; }
static void get(Cdr& c, Header& h) { c >> h.sec >> h.nanosec >> h.frame_id; }

struct JointState {  // sensor_msgs/JointState
    Header header; std::vector<std::string> name; std::vector<double> position, velocity, effort;
    static constexpr const char* type_name = "sensor_msgs::msg::dds_::JointState_";
    void put(Cdr& c) const { ::put(c, header); c << name << position << velocity << effort; }
    void get(Cdr& c) { ::get(c, header); c >> name >> position >> velocity >> effort; }
};
struct Vector3Stamped {  // geometry_msgs/Vector3Stamped
    Header header; double x = 0, y = 0, z = 0;
    static constexpr const char* type_name = "geometry_msgs::msg::dds_::Vector3Stamped_";
    void put(Cdr& c) const { ::put(c, header); c << x << y << z; }
    void get(Cdr& c) { ::get(c, header); c >> x >> y >> z; }
};
struct DriveCommand {  // fly_msgs/DriveCommand (msgs/msg/DriveCommand.msg)
    enum : uint8_t { SET_FREQUENCY = 1, SET_AMPLITUDE = 2, SET_OFFSET = 4, SET_DELTA2 = 8, SET_DELTA3 = 16 };
    Header header; uint8_t fields = 0;
    double power_frequency_hz = 0, power_amplitude_m = 0, power_offset_m = 0, delta2_m = 0, delta3_m = 0;
    uint8_t origin = 0;  // 0 = ORIGIN_OPERATOR
    static constexpr const char* type_name = "fly_msgs::msg::dds_::DriveCommand_";
    void put(Cdr& c) const {
        ::put(c, header);
        c << fields << power_frequency_hz << power_amplitude_m << power_offset_m << delta2_m << delta3_m << origin;
    }
    void get(Cdr& c) {
        ::get(c, header);
        c >> fields >> power_frequency_hz >> power_amplitude_m >> power_offset_m >> delta2_m >> delta3_m >> origin;
    }
};

// One TopicDataType for any of the structs above: keyless, 4-byte encapsulation header (CDR_LE on x86).
template <class T>
class RosType : public TopicDataType {
public:
    explicit RosType(uint32_t max_size) {
        setName(T::type_name);
        m_typeSize = max_size + 4;  // Fast DDS's pools preallocate this; larger samples still reallocate
        m_isGetKeyDefined = false;
        auto_fill_type_object(false);
        auto_fill_type_information(false);
    }
    bool serialize(void* data, SerializedPayload_t* payload) override {
        FastBuffer buf(reinterpret_cast<char*>(payload->data), payload->max_size);
        Cdr cdr(buf, Cdr::DEFAULT_ENDIAN, Cdr::DDS_CDR);
        payload->encapsulation = cdr.endianness() == Cdr::BIG_ENDIANNESS ? CDR_BE : CDR_LE;
        try {
            cdr.serialize_encapsulation();
            static_cast<T*>(data)->put(cdr);
        } catch (eprosima::fastcdr::exception::Exception&) { return false; }
        payload->length = static_cast<uint32_t>(cdr.getSerializedDataLength());
        return true;
    }
    bool deserialize(SerializedPayload_t* payload, void* data) override {
        FastBuffer buf(reinterpret_cast<char*>(payload->data), payload->length);
        Cdr cdr(buf, Cdr::DEFAULT_ENDIAN, Cdr::DDS_CDR);
        try {
            cdr.read_encapsulation();
            payload->encapsulation = cdr.endianness() == Cdr::BIG_ENDIANNESS ? CDR_BE : CDR_LE;
            static_cast<T*>(data)->get(cdr);
        } catch (eprosima::fastcdr::exception::Exception& e) {
            note(std::string("cannot deserialize a ") + T::type_name + ": " + e.what());
            return false;
        }
        return true;
    }
    std::function<uint32_t()> getSerializedSizeProvider(void* data) override {
        return [data]() -> uint32_t {  // measure by serializing into a growing buffer
            FastBuffer buf;
            Cdr cdr(buf, Cdr::DEFAULT_ENDIAN, Cdr::DDS_CDR);
            cdr.serialize_encapsulation();
            static_cast<T*>(data)->put(cdr);
            return static_cast<uint32_t>(cdr.getSerializedDataLength());
        };
    }
    void* createData() override { return new T(); }
    void deleteData(void* data) override { delete static_cast<T*>(data); }
    bool getKey(void*, InstanceHandle_t*, bool) override { return false; }
};

// ---- Fast DDS's log to stderr (a run of identical lines is collapsed); errors and security
// warnings are kept to explain a failure ----
class StderrLog : public LogConsumer {
public:
    void Consume(const Log::Entry& e) override {
        const char* kind = e.kind == Log::Error ? "Error" : e.kind == Log::Warning ? "Warning" : "Info";
        const std::string category = e.context.category ? e.context.category : "";
        std::string line = std::string("[fastdds ") + kind + " " + category + "] " + e.message;
        std::lock_guard<std::mutex> lock(stderr_mutex);
        if (line == last_) { ++repeats_; return; }
        if (repeats_) std::cerr << "  (last line repeated " << repeats_ << " more times)\n";
        repeats_ = 0;
        last_ = line;
        std::cerr << line << "\n";
        bool keep = e.kind == Log::Error || category.compare(0, 8, "SECURITY") == 0;
        if (keep && e.message.find_first_not_of(" \n") != std::string::npos &&
            std::find(reasons_.begin(), reasons_.end(), e.message) == reasons_.end())
            reasons_.push_back(e.message);
    }
    static std::string reasons() {  // what Fast DDS said, oldest first
        Log::Flush();
        std::lock_guard<std::mutex> lock(stderr_mutex);
        std::string all;
        for (auto& r : reasons_) {
            std::string one = r.substr(0, r.find_last_not_of(" \n") + 1);
            all += (all.empty() ? "" : " | ") + one;
        }
        return all;
    }
private:
    static std::vector<std::string> reasons_;
    static std::string last_;
    static int repeats_;
};
std::vector<std::string> StderrLog::reasons_;
std::string StderrLog::last_;
int StderrLog::repeats_ = 0;

// ---- listeners: counts gathered from Fast DDS's callbacks ----
class ParticipantCounter : public DomainParticipantListener {  // remote participants, each counted once
public:
    using GUID = eprosima::fastrtps::rtps::GUID_t;
    std::mutex mutex;
    std::set<GUID> discovered, authorized, unauthorized;
    void on_participant_discovery(DomainParticipant*, ParticipantDiscoveryInfo&& info) override {
        if (info.status != ParticipantDiscoveryInfo::DISCOVERED_PARTICIPANT) return;
        { std::lock_guard<std::mutex> lock(mutex); discovered.insert(info.info.m_guid); }
        std::ostringstream o;
        o << "discovered participant '" << info.info.m_participantName << "' " << info.info.m_guid;
        note(o.str());
    }
#if HAVE_SECURITY
    void onParticipantAuthentication(DomainParticipant*,
                                     eprosima::fastrtps::rtps::ParticipantAuthenticationInfo&& info) override {
        bool ok = info.status == eprosima::fastrtps::rtps::ParticipantAuthenticationInfo::AUTHORIZED_PARTICIPANT;
        bool first;
        {
            std::lock_guard<std::mutex> lock(mutex);
            first = (ok ? authorized : unauthorized).insert(info.guid).second;
        }
        std::ostringstream o;
        o << (ok ? "authorized" : "UNAUTHORIZED") << " participant " << info.guid;
        if (first) note(o.str());
    }
#endif
    int count(const std::set<GUID>& which) { std::lock_guard<std::mutex> lock(mutex); return (int)which.size(); }
};

struct MatchCounts {  // from on_*_matched: current_count, its highest value, total_count
    std::atomic<int> current{0}, highest{0}, total{0};
    void update(int cur, int tot) {
        current = cur; total = tot;
        int h = highest;
        while (cur > h && !highest.compare_exchange_weak(h, cur)) {}
    }
};

class WriterCounter : public DataWriterListener {
public:
    MatchCounts m;
    void on_publication_matched(DataWriter*, const PublicationMatchedStatus& s) override {
        m.update(s.current_count, s.total_count);
        note("publication matched, current_count " + std::to_string(s.current_count));
    }
};

class WingAngleReader : public DataReaderListener {
public:
    MatchCounts m;
    std::atomic<long> samples{0};
    std::mutex mutex;
    std::condition_variable got_first;
    bool have_first = false;
    JointState first;
    Clock::time_point start = Clock::now(), first_at, last_at;
    void on_subscription_matched(DataReader*, const SubscriptionMatchedStatus& s) override {
        m.update(s.current_count, s.total_count);
        note("subscription matched, current_count " + std::to_string(s.current_count));
    }
    void on_data_available(DataReader* reader) override {
        JointState msg;
        SampleInfo info;
        while (reader->take_next_sample(&msg, &info) == ReturnCode_t::RETCODE_OK) {
            if (!info.valid_data) continue;
            ++samples;
            std::lock_guard<std::mutex> lock(mutex);
            last_at = Clock::now();
            if (!have_first) { first = msg; have_first = true; first_at = last_at; got_first.notify_all(); }
        }
    }
};

// ---- small helpers ----
static std::string json_str(const std::string& s) {
    std::string out = "\"";
    for (unsigned char c : s) {
        if (c == '"' || c == '\\') { out += '\\'; out += static_cast<char>(c); }
        else if (c < 0x20) { char b[8]; snprintf(b, sizeof b, "\\u%04x", c); out += b; }
        else out += static_cast<char>(c);
    }
    return out + "\"";
}
static std::string json_num(double v) { std::ostringstream o; o.precision(17); o << v; return o.str(); }
static std::string json_matched(const MatchCounts& m) {
    return "{\"current\":" + std::to_string(m.current) + ",\"highest\":" + std::to_string(m.highest) +
           ",\"total\":" + std::to_string(m.total) + "}";
}
[[noreturn]] static void usage(const std::string& why, int code = 2) {
    std::cerr << "secure_peer: " << why << "\nusage: secure_peer [--domain N] [--namespace /fly] [--enclave DIR] "
              << "[--timeout S] [--frame-id F] [--verbose] listen SECONDS | setpoint YAW_NM SECONDS | command AMPLITUDE_M SECONDS\n";
    std::exit(code);
}
static double number(const std::string& s, const char* what) {
    try { size_t n; double v = std::stod(s, &n); if (n == s.size()) return v; } catch (std::exception&) {}
    usage(std::string("not a number for ") + what + ": " + s);
}
[[noreturn]] static void fail(const std::string& what) {
    Log::Flush();
    note(what);
    std::string reasons = StderrLog::reasons();
    if (!reasons.empty()) note("Fast DDS said: " + reasons);
    std::exit(1);
}
static void sleep_s(double s) { std::this_thread::sleep_for(std::chrono::duration<double>(s)); }

int main(int argc, char** argv) {
    int domain = std::getenv("ROS_DOMAIN_ID") ? std::atoi(std::getenv("ROS_DOMAIN_ID")) : 0;
    std::string ns = "/fly", enclave, frame_id = "body";
    double timeout = 10;
    bool verbose = false;
    std::vector<std::string> pos;
    for (int i = 1; i < argc; ++i) {
        std::string a = argv[i];
        auto value = [&]() -> std::string { if (i + 1 >= argc) usage("missing value after " + a); return argv[++i]; };
        if (a == "--domain") domain = static_cast<int>(number(value(), "--domain"));
        else if (a == "--namespace") ns = value();
        else if (a == "--enclave") enclave = value();
        else if (a == "--timeout") timeout = number(value(), "--timeout");
        else if (a == "--frame-id") frame_id = value();
        else if (a == "--verbose") verbose = true;
        else if (a == "-h" || a == "--help") usage("an independent Fast DDS peer for flystand's tests", 0);
        else if (a.size() > 1 && a[0] == '-' && a[1] == '-') usage("unknown option " + a);
        else pos.push_back(a);
    }
    if (pos.empty()) usage("missing MODE");
    const std::string mode = pos[0];
    if (!((mode == "listen" && pos.size() == 2) || ((mode == "setpoint" || mode == "command") && pos.size() == 3)))
        usage("bad MODE or argument count");
    const double seconds = number(pos.back(), "SECONDS");
    const double value = pos.size() == 3 ? number(pos[1], mode == "setpoint" ? "YAW_NM" : "AMPLITUDE_M") : 0;
    if (domain < 0 || domain > 232) usage("domain must be 0..232");
    while (ns.size() > 1 && ns.back() == '/') ns.pop_back();
    if (ns.empty() || ns[0] != '/') ns = "/" + ns;
    const std::string prefix = "rt" + (ns == "/" ? std::string() : ns) + "/";

    Log::ClearConsumers();
    Log::RegisterConsumer(std::unique_ptr<LogConsumer>(new StderrLog()));
    Log::SetVerbosity(verbose ? Log::Info : Log::Warning);

    // ---- participant ----
    DomainParticipantQos pq = PARTICIPANT_QOS_DEFAULT;
    pq.name("secure_peer");
    const bool security = !enclave.empty();
    std::string missing;  // enclave files that cannot be read
    if (security) {
        char* real = realpath(enclave.c_str(), nullptr);
        if (!real) fail("enclave directory not found: " + enclave);
        std::string dir = real;
        free(real);
        auto file = [&](const char* name) {  // Fast DDS names no file when one is missing: say it here
            std::string path = dir + "/" + name;
            if (access(path.c_str(), R_OK) != 0) missing += std::string(missing.empty() ? "" : ", ") + path;
            return "file://" + path;
        };
        auto& props = pq.properties().properties();
        props.emplace_back("dds.sec.auth.plugin", "builtin.PKI-DH");
        props.emplace_back("dds.sec.auth.builtin.PKI-DH.identity_ca", file("identity_ca.cert.pem"));
        props.emplace_back("dds.sec.auth.builtin.PKI-DH.identity_certificate", file("cert.pem"));
        props.emplace_back("dds.sec.auth.builtin.PKI-DH.private_key", file("key.pem"));
        props.emplace_back("dds.sec.access.plugin", "builtin.Access-Permissions");
        props.emplace_back("dds.sec.access.builtin.Access-Permissions.permissions_ca", file("permissions_ca.cert.pem"));
        props.emplace_back("dds.sec.access.builtin.Access-Permissions.governance", file("governance.p7s"));
        props.emplace_back("dds.sec.access.builtin.Access-Permissions.permissions", file("permissions.p7s"));
        props.emplace_back("dds.sec.crypto.plugin", "builtin.AES-GCM-GMAC");
        if (!missing.empty()) note("missing enclave files: " + missing);
    }
    // Discovery: the default multicast SPDP locator plus the loopback unicast ports of participant ids
    // 0..9 (7400 + 250*domain + 10 + 2*id), so it also works where lo carries no multicast.
    auto& peers = pq.wire_protocol().builtin.initialPeersList;
    eprosima::fastrtps::rtps::Locator_t mc;
    eprosima::fastrtps::rtps::IPLocator::setIPv4(mc, "239.255.0.1");
    mc.port = 7400 + 250 * domain;
    peers.push_back(mc);
    for (int id = 0; id < 10; ++id) {
        eprosima::fastrtps::rtps::Locator_t uc;
        eprosima::fastrtps::rtps::IPLocator::setIPv4(uc, "127.0.0.1");
        uc.port = 7400 + 250 * domain + 10 + 2 * id;
        peers.push_back(uc);
    }

    // UDPv4 only: Fast DDS's default shared-memory transport lives in /dev/shm, which network namespaces
    // do not separate, so two tests' peers would find each other through it.
    pq.transport().use_builtin_transports = false;
    pq.transport().user_transports.push_back(std::make_shared<eprosima::fastdds::rtps::UDPv4TransportDescriptor>());

    ParticipantCounter plistener;
    DomainParticipant* participant = DomainParticipantFactory::get_instance()->create_participant(
        domain, pq, &plistener, StatusMask::none());
    if (!participant)
        fail("cannot create the DDS participant" + (security ? " with enclave " + enclave : std::string()) +
             (missing.empty() ? "" : " (missing files: " + missing + ")"));

    TopicQos tq = TOPIC_QOS_DEFAULT;
    auto endpoint_qos = [](auto& q, int depth) {
        q.reliability().kind = RELIABLE_RELIABILITY_QOS;
        q.durability().kind = VOLATILE_DURABILITY_QOS;
        q.history().kind = KEEP_LAST_HISTORY_QOS;
        q.history().depth = depth;
    };
    std::ostringstream out;
    out << "{\"mode\":" << json_str(mode) << ",\"security\":" << (security ? "true" : "false")
        << ",\"domain\":" << domain << ",\"namespace\":" << json_str(ns);

    if (mode == "listen") {
        TypeSupport type(new RosType<JointState>(1024));
        type.register_type(participant);
        Topic* topic = participant->create_topic(prefix + "wing_angle", type.get_type_name(), tq);
        Subscriber* sub = topic ? participant->create_subscriber(SUBSCRIBER_QOS_DEFAULT) : nullptr;
        DataReaderQos rq = DATAREADER_QOS_DEFAULT;
        endpoint_qos(rq, 200);
        WingAngleReader rl;
        DataReader* reader = sub ? sub->create_datareader(topic, rq, &rl, StatusMask::all()) : nullptr;
        if (!reader) fail("cannot create the reader on " + prefix + "wing_angle");
        bool got_first;
        {
            std::unique_lock<std::mutex> lock(rl.mutex);
            const auto deadline = rl.start + std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(timeout));
            got_first = rl.got_first.wait_until(lock, deadline, [&] { return rl.have_first; });
        }
        if (got_first) sleep_s(seconds);
        else note("no wing angle within " + json_num(timeout) + " s");
        reader->set_listener(nullptr);
        std::unique_lock<std::mutex> lock(rl.mutex);
        out << ",\"topic\":" << json_str(prefix + "wing_angle") << ",\"wing_angle_samples\":" << rl.samples
            << ",\"matched_writers\":" << rl.m.highest << ",\"matched\":" << json_matched(rl.m) << ",\"joint_names\":[";
        for (size_t i = 0; i < rl.first.name.size(); ++i) out << (i ? "," : "") << json_str(rl.first.name[i]);
        out << "],\"first_position\":[";
        for (size_t i = 0; i < rl.first.position.size(); ++i) out << (i ? "," : "") << json_num(rl.first.position[i]);
        out << "]";
        if (rl.have_first) {  // when the first sample came, and the rate from the first to the last one
            std::chrono::duration<double> first_s = rl.first_at - rl.start, span = rl.last_at - rl.first_at;
            out << ",\"first_sample_s\":" << json_num(first_s.count());
            if (span.count() > 0) out << ",\"rate_hz\":" << json_num((rl.samples - 1) / span.count());
        }
        lock.unlock();
        sub->delete_datareader(reader);
    } else {
        const bool is_setpoint = mode == "setpoint";
        const std::string name = prefix + (is_setpoint ? "torque_setpoint" : "drive/command");
        TypeSupport type(is_setpoint ? static_cast<TopicDataType*>(new RosType<Vector3Stamped>(128))
                                     : static_cast<TopicDataType*>(new RosType<DriveCommand>(128)));
        type.register_type(participant);
        Topic* topic = participant->create_topic(name, type.get_type_name(), tq);
        Publisher* pub = topic ? participant->create_publisher(PUBLISHER_QOS_DEFAULT) : nullptr;
        DataWriterQos wq = DATAWRITER_QOS_DEFAULT;
        endpoint_qos(wq, 20);
        WriterCounter wl;
        DataWriter* writer = pub ? pub->create_datawriter(topic, wq, &wl, StatusMask::all()) : nullptr;
        if (!writer) fail("cannot create the writer on " + name + " (permissions?)");
        auto deadline = Clock::now() + std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(timeout));
        while (wl.m.current == 0 && Clock::now() < deadline) sleep_s(0.02);
        if (wl.m.current == 0) note("no reader matched " + name + " within " + json_num(timeout) + " s");
        Vector3Stamped sp;
        sp.header.frame_id = frame_id;
        sp.z = value;
        DriveCommand cmd;
        cmd.header.frame_id = frame_id;
        cmd.fields = DriveCommand::SET_AMPLITUDE;
        cmd.power_amplitude_m = value;
        cmd.origin = 0;
        long sent = 0, failed = 0;
        const long count = std::max(0L, static_cast<long>(seconds * 10 + 0.5));
        auto next = Clock::now();
        for (long i = 0; i < count; ++i) {
            bool ok = is_setpoint ? writer->write(&sp) : writer->write(&cmd);
            ++(ok ? sent : failed);
            next += std::chrono::milliseconds(100);
            std::this_thread::sleep_until(next);
        }
        writer->wait_for_acknowledgments(eprosima::fastrtps::Duration_t(1, 0));
        out << ",\"topic\":" << json_str(name) << ",\"matched_readers\":" << wl.m.highest << ",\"matched\":"
            << json_matched(wl.m) << ",\"sent\":" << sent << ",\"failed\":" << failed;
        writer->set_listener(nullptr);
        pub->delete_datawriter(writer);
    }

    out << ",\"discovered_participants\":" << plistener.count(plistener.discovered);
    if (security) out << ",\"authorized_participants\":" << plistener.count(plistener.authorized)
                      << ",\"unauthorized_participants\":" << plistener.count(plistener.unauthorized);
    out << "}";
    participant->set_listener(nullptr);
    participant->delete_contained_entities();
    DomainParticipantFactory::get_instance()->delete_participant(participant);
    Log::Flush();
    std::cout << out.str() << std::endl;
    return 0;
}
