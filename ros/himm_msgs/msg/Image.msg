# Encoded image bytes. RGB: "jpeg" or "png". Depth: "png16_mm" or "f32_m".
string encoding
uint8[] data
