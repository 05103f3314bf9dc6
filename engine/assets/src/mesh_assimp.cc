// OBJ, PLY, STL, DAE, FBX and the other formats assimp reads. Node transforms are baked in
// (aiProcess_PreTransformVertices); points and lines are dropped.
#include <assimp/postprocess.h>
#include <assimp/scene.h>

#include <assimp/Importer.hpp>
#include <filesystem>

#include "mesh_loaders.h"
#include "sar/core/error.h"
#include "sar/core/paths.h"

namespace sar::internal {

Mesh LoadWithAssimp(const std::string& path) {
  Assimp::Importer importer;
  // Files from other tools are often slightly broken; ValidateDataStructure turns the worst of
  // that into an error instead of undefined behaviour later.
  const unsigned flags = aiProcess_Triangulate | aiProcess_JoinIdenticalVertices | aiProcess_GenSmoothNormals |
                         aiProcess_PreTransformVertices | aiProcess_SortByPType | aiProcess_ValidateDataStructure |
                         aiProcess_FindInvalidData;
  importer.SetPropertyInteger(AI_CONFIG_PP_SBP_REMOVE, aiPrimitiveType_POINT | aiPrimitiveType_LINE);
  const aiScene* scene = importer.ReadFile(path, flags);
  if (!scene || (scene->mFlags & AI_SCENE_FLAGS_INCOMPLETE) || !scene->mRootNode) {
    const std::string why = importer.GetErrorString();
    throw InputError({path, 0, 0, ""}, "cannot read mesh: " + (why.empty() ? std::string("incomplete scene") : why));
  }
  Mesh mesh;
  std::vector<int> texture_of_material(scene->mNumMaterials, -1);
  for (unsigned i = 0; i < scene->mNumMaterials; ++i) {
    const aiMaterial* m = scene->mMaterials[i];
    MeshMaterial mat;
    mat.name = m->GetName().C_Str();
    aiColor4D c(1, 1, 1, 1);
    if (m->Get(AI_MATKEY_BASE_COLOR, c) == AI_SUCCESS || m->Get(AI_MATKEY_COLOR_DIFFUSE, c) == AI_SUCCESS) {
      mat.base_color = Eigen::Vector4f(c.r, c.g, c.b, c.a);
    }
    aiString tex_path;
    if (m->GetTexture(aiTextureType_DIFFUSE, 0, &tex_path) == AI_SUCCESS ||
        m->GetTexture(aiTextureType_BASE_COLOR, 0, &tex_path) == AI_SUCCESS) {
      try {
        Image img;
        if (const aiTexture* embedded = scene->GetEmbeddedTexture(tex_path.C_Str())) {
          if (embedded->mHeight == 0) {  // compressed (PNG/JPEG bytes)
            img = DecodeImage(reinterpret_cast<const uint8_t*>(embedded->pcData), embedded->mWidth, path);
          } else {
            img = Image(static_cast<int>(embedded->mWidth), static_cast<int>(embedded->mHeight));
            for (size_t p = 0; p < static_cast<size_t>(img.width) * img.height; ++p) {
              const aiTexel& t = embedded->pcData[p];
              img.rgba[p * 4 + 0] = t.r, img.rgba[p * 4 + 1] = t.g, img.rgba[p * 4 + 2] = t.b,
                               img.rgba[p * 4 + 3] = t.a;
            }
          }
        } else {
          std::string rel = tex_path.C_Str();
          std::replace(rel.begin(), rel.end(), '\\', '/');
          img = LoadImage(ResolveBeside(path, rel));
        }
        mat.texture = static_cast<int>(mesh.textures.size());
        mesh.textures.push_back(std::move(img));
      } catch (const InputError& e) {
        mesh.warnings.push_back("material '" + mat.name + "': texture skipped: " + e.what());
      }
    }
    mesh.materials.push_back(mat);
  }
  for (unsigned mi = 0; mi < scene->mNumMeshes; ++mi) {
    const aiMesh* am = scene->mMeshes[mi];
    if (!(am->mPrimitiveTypes & aiPrimitiveType_TRIANGLE)) continue;
    MeshPrimitive p;
    p.positions.reserve(am->mNumVertices);
    for (unsigned v = 0; v < am->mNumVertices; ++v) {
      p.positions.emplace_back(am->mVertices[v].x, am->mVertices[v].y, am->mVertices[v].z);
      if (am->mNormals) p.normals.emplace_back(am->mNormals[v].x, am->mNormals[v].y, am->mNormals[v].z);
      if (am->mColors[0]) {
        const aiColor4D& c = am->mColors[0][v];
        p.colors.emplace_back(c.r, c.g, c.b, c.a);
      }
      // assimp's texture origin is bottom-left; ours (glTF's, the image's) is top-left.
      if (am->mTextureCoords[0]) p.uvs.emplace_back(am->mTextureCoords[0][v].x, 1.0f - am->mTextureCoords[0][v].y);
    }
    for (unsigned f = 0; f < am->mNumFaces; ++f) {
      const aiFace& face = am->mFaces[f];
      if (face.mNumIndices != 3) continue;
      p.indices.insert(p.indices.end(), {face.mIndices[0], face.mIndices[1], face.mIndices[2]});
    }
    p.material = am->mMaterialIndex < mesh.materials.size() ? static_cast<int>(am->mMaterialIndex) : -1;
    mesh.primitives.push_back(std::move(p));
  }
  return mesh;
}

}  // namespace sar::internal
