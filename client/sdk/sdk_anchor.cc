// The SDK's shared libraries are made of whole internal archives (client/sdk/CMakeLists.txt);
// a library target needs one source of its own.
namespace himm::sdk {
int SdkAnchor() { return 0; }
}  // namespace himm::sdk
