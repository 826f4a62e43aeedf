#pragma once

// Options shared by ingest, episodic and semantic memory: the embedding spaces each uses and
// what the server computes for the client (YAML section `semantic:`).

#include <string>

namespace himm::server {

// What the server adds to an observation the client sent without it.
struct SemanticOptions {
  // A global embedding in image_space when the client sent none. Default: true.
  bool embed_images = true;
  // The space observations' images are embedded into; its provider must embed images
  // (builtin himm-image-v1, or an endpoint with images: true). Default: himm-image-v1.
  std::string image_space = "himm-image-v1";
  // Region embeddings from the label text, standing in for CLIP region embeddings, when the
  // region has none. Default: true.
  bool embed_region_labels = true;
  // Region 3D boxes from depth inside the mask (or 2D box) and the pose. Default: true.
  bool compute_region_boxes = true;
  // The space region labels are embedded into, and goal queries search by default. Its
  // provider must embed text (builtin himm-text-v1 or an endpoint). Default: himm-text-v1.
  std::string region_label_space = "himm-text-v1";
  // Goal-query evidence below this cosine similarity is left out. Default: 0.5 (with
  // himm-text-v1, a label sharing the component's head word scores 0.6 to 1).
  double min_region_similarity = 0.5;
  // The space rules' questions are embedded into for retrieval (MiniLM through an endpoint
  // when configured). Default: himm-text-v1.
  std::string rule_space = "himm-text-v1";
  // A new rule whose text is at least this similar (himm-text-v1 cosine) to a stored rule with
  // the same key and form is merged into it. Default: 0.9.
  double rule_merge_similarity = 0.9;
};

}  // namespace himm::server
