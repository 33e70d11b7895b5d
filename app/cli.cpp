#include "cli.h"

#include <cerrno>
#include <cmath>
#include <cstdlib>
#include <sstream>

namespace corrode {

ArgParser::ArgParser(std::string command, std::string summary)
    : mCommand(std::move(command)), mSummary(std::move(summary)) {
    flag("help", "print this help and exit");
}

void ArgParser::flag(const std::string& name, const std::string& help) {
    mSpecs.push_back({name, "", help, "", false});
}

void ArgParser::option(const std::string& name, const std::string& valueName,
                       const std::string& help, const std::string& defaultValue) {
    mSpecs.push_back({name, valueName, help, defaultValue, true});
}

const ArgParser::Spec* ArgParser::find(const std::string& name) const {
    for (const Spec& s : mSpecs)
        if (s.name == name) return &s;
    return nullptr;
}

std::string ArgParser::parse(const std::vector<std::string>& args) {
    for (size_t i = 0; i < args.size(); ++i) {
        const std::string& a = args[i];
        if (a.rfind("--", 0) != 0)
            return mCommand + ": unexpected argument '" + a + "' (see '" + mCommand + " --help')";
        std::string name = a.substr(2), value;
        const size_t eq = name.find('=');
        const bool inlineValue = eq != std::string::npos;
        if (inlineValue) {
            value = name.substr(eq + 1);
            name = name.substr(0, eq);
        }
        const Spec* s = find(name);
        if (!s) return mCommand + ": unknown option '--" + name + "' (see '" + mCommand + " --help')";
        if (s->takesValue) {
            if (!inlineValue) {
                if (i + 1 >= args.size())
                    return mCommand + ": option '--" + name + "' needs a value " + s->valueName;
                value = args[++i];
            }
            mValues[name] = value;
        } else {
            if (inlineValue) return mCommand + ": flag '--" + name + "' takes no value";
            mValues[name] = "1";
        }
    }
    return {};
}

std::string ArgParser::usage() const {
    std::ostringstream os;
    os << "usage: " << mCommand << " [options]\n" << mSummary << "\n\noptions:\n";
    for (const Spec& s : mSpecs) {
        std::string left = "  --" + s.name + (s.takesValue ? " " + s.valueName : "");
        if (left.size() < 28) left.resize(28, ' ');
        else left += "  ";
        os << left << s.help;
        if (!s.defaultValue.empty()) os << " (default " << s.defaultValue << ")";
        os << "\n";
    }
    return os.str();
}

bool ArgParser::has(const std::string& name) const { return mValues.count(name) > 0; }

std::string ArgParser::get(const std::string& name) const {
    auto it = mValues.find(name);
    if (it != mValues.end()) return it->second;
    const Spec* s = find(name);
    return s ? s->defaultValue : "";
}

long ArgParser::getInt(const std::string& name, long lo, long hi, std::string* error) const {
    const std::string v = get(name);
    char* end = nullptr;
    errno = 0;
    const long x = std::strtol(v.c_str(), &end, 10);
    if (v.empty() || *end != '\0' || errno != 0 || x < lo || x > hi) {
        *error = mCommand + ": --" + name + " expects an integer in [" + std::to_string(lo) + ", " +
                 std::to_string(hi) + "], got '" + v + "'";
        return 0;
    }
    return x;
}

double ArgParser::getDouble(const std::string& name, double lo, double hi, std::string* error) const {
    const std::string v = get(name);
    char* end = nullptr;
    const double x = std::strtod(v.c_str(), &end);
    if (v.empty() || *end != '\0' || !std::isfinite(x) || x < lo || x > hi) {
        std::ostringstream os;
        os << mCommand << ": --" << name << " expects a number in [" << lo << ", " << hi
           << "], got '" << v << "'";
        *error = os.str();
        return 0;
    }
    return x;
}

bool ArgParser::getSize(const std::string& name, int maxSide, int* w, int* h, std::string* error) const {
    const std::string v = get(name);
    const size_t x = v.find('x');
    char* e1 = nullptr;
    char* e2 = nullptr;
    long a = -1, b = -1;
    if (x != std::string::npos) {
        const std::string sa = v.substr(0, x), sb = v.substr(x + 1);
        a = std::strtol(sa.c_str(), &e1, 10);
        b = std::strtol(sb.c_str(), &e2, 10);
        if (sa.empty() || sb.empty() || *e1 || *e2) a = -1;
    }
    if (a < 1 || b < 1 || a > maxSide || b > maxSide) {
        *error = mCommand + ": --" + name + " expects WIDTHxHEIGHT with sides in [1, " +
                 std::to_string(maxSide) + "], got '" + v + "'";
        return false;
    }
    *w = int(a);
    *h = int(b);
    return true;
}

}  // namespace corrode
