#pragma once
// A small command-line parser for the subcommands: declared options with help text, values
// checked at the boundary, errors that name the option and what was expected.

#include <map>
#include <string>
#include <vector>

namespace corrode {

// Exit codes shared by every subcommand.
constexpr int kExitOk = 0;
constexpr int kExitInternal = 1;
constexpr int kExitBadInput = 2;

class ArgParser {
public:
    ArgParser(std::string command, std::string summary);

    // A flag takes no value; an option takes one (`--name VALUE` or `--name=VALUE`).
    void flag(const std::string& name, const std::string& help);
    void option(const std::string& name, const std::string& valueName, const std::string& help,
                const std::string& defaultValue = "");

    // Returns an empty string on success, else the message to print (exit code 2).
    std::string parse(const std::vector<std::string>& args);
    std::string usage() const;

    bool has(const std::string& name) const;
    std::string get(const std::string& name) const;
    // Typed accessors: set *error (and return 0) when the value is not a number in [lo, hi].
    long getInt(const std::string& name, long lo, long hi, std::string* error) const;
    double getDouble(const std::string& name, double lo, double hi, std::string* error) const;
    // "WxH" -> width, height; error when malformed or outside [1, maxSide].
    bool getSize(const std::string& name, int maxSide, int* w, int* h, std::string* error) const;

private:
    struct Spec {
        std::string name, valueName, help, defaultValue;
        bool takesValue = false;
    };
    std::string mCommand, mSummary;
    std::vector<Spec> mSpecs;
    std::map<std::string, std::string> mValues;
    const Spec* find(const std::string& name) const;
};

}  // namespace corrode
